//! The components a game puts on its entities, and the report the solver leaves on them: a file
//! for the bones, one for the tips and their targets.

mod effector;
mod joint;

pub use effector::{IkEffector, IkFade, IkLayer, IkReport, IkSettings, IkStatus, IkTarget};
pub use joint::{Joint, JointLayer, JointPose};
pub(crate) use joint::{drawable, unit, unit_rotation};
