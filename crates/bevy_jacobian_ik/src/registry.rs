//! [`IkCorePlugin`]: what every pass of the solve shares.

use bevy::prelude::*;
use jacobian_ik::{AngleLimits, Method, SolverSettings, StopReason};

use crate::chain_state::{ChainCold, ChainState};
use crate::execution::IkExecution;
use crate::lod::{IkLevelOfDetail, IkPriority};
use crate::slots::{JointSeen, JointSlots};
use crate::structure::{self, IkStructure};
use crate::{
    IkChain, IkEffector, IkFade, IkLayer, IkReport, IkSettings, IkStatus, IkTarget, Joint,
    JointLayer, JointPose,
};

/// What both passes of the solve share: the components and resources registered for
/// reflection, the [`IkExecution`] resource, what the plugin keeps on every [`Joint`] and
/// [`IkEffector`], and the tracking of edits that tells an unchanged chain from one to rebuild.
/// [`IkSolvePlugin`](crate::IkSolvePlugin) and [`IkLayerPlugin`](crate::IkLayerPlugin) add it
/// when the app has not.
pub struct IkCorePlugin;

impl Plugin for IkCorePlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<Joint>()
            .register_type::<jacobian_ik::Joint>()
            .register_type::<AngleLimits>()
            .register_type::<JointPose>()
            .register_type::<IkEffector>()
            .register_type::<IkSettings>()
            .register_type::<SolverSettings>()
            .register_type::<Method>()
            .register_type::<IkTarget>()
            .register_type::<IkReport>()
            .register_type::<IkStatus>()
            .register_type::<StopReason>()
            .register_type::<IkChain>()
            .register_type::<IkLayer>()
            .register_type::<IkFade>()
            .register_type::<JointLayer>()
            .register_type::<IkExecution>()
            .register_type::<IkLevelOfDetail>()
            .register_type::<IkPriority>()
            // The plugin's own bookkeeping, reflected for inspectors to read (an edit from
            // outside is undone; see each type).
            .register_type::<ChainState>()
            .register_type::<ChainCold>()
            .register_type::<JointSeen>()
            .register_type::<IkStructure>()
            .register_type::<JointSlots>()
            .init_resource::<IkExecution>()
            // What the systems keep on joints and effectors. Registered here rather than in the
            // components' `require` so that the components do not depend on the systems' files.
            .register_required_components::<Joint, JointSeen>()
            .register_required_components::<IkEffector, IkChain>();
        structure::build(app);
    }
}

/// Adds [`IkCorePlugin`] unless the app has it.
pub(crate) fn ensure_core(app: &mut App) {
    if !app.is_plugin_added::<IkCorePlugin>() {
        app.add_plugins(IkCorePlugin);
    }
}
