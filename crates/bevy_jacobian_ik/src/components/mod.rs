//! The components a game puts on its entities, and the report the solver leaves on them: a file
//! for the bones, one for the tips and their targets, one for the report.

mod effector;
mod joint;
mod report;

pub use effector::{IkEffector, IkFade, IkLayer, IkSettings, IkTarget};
pub use joint::{Joint, JointLayer, JointPose};
pub(crate) use joint::{drawable, unit, unit_rotation};
pub use report::{IkReport, IkStatus};
