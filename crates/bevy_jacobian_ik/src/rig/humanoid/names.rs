//! A humanoid's bones found by name, in the naming conventions real files use.

use bevy::prelude::*;

/// A bone the humanoid preset finds by name.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[reflect(Debug, PartialEq)]
pub enum HumanBone {
    #[allow(missing_docs)]
    Neck,
    #[allow(missing_docs)]
    Head,
    #[allow(missing_docs)]
    LeftUpperArm,
    #[allow(missing_docs)]
    LeftLowerArm,
    #[allow(missing_docs)]
    LeftHand,
    #[allow(missing_docs)]
    RightUpperArm,
    #[allow(missing_docs)]
    RightLowerArm,
    #[allow(missing_docs)]
    RightHand,
    #[allow(missing_docs)]
    LeftUpperLeg,
    #[allow(missing_docs)]
    LeftLowerLeg,
    #[allow(missing_docs)]
    LeftFoot,
    #[allow(missing_docs)]
    RightUpperLeg,
    #[allow(missing_docs)]
    RightLowerLeg,
    #[allow(missing_docs)]
    RightFoot,
}

/// The naming conventions tried, in this order: each bone's name in the convention, as a file
/// exported from that tool names it.
pub const CONVENTIONS: [&str; 4] = ["Mixamo", "Blender / Rigify", "VRM 1.0", "Unreal mannequin"];

impl HumanBone {
    /// Every bone, the required ones first; [`Neck`](Self::Neck) alone may be missing (the
    /// head's parent stands in).
    pub const ALL: [HumanBone; 14] = [
        HumanBone::Head,
        HumanBone::LeftUpperArm,
        HumanBone::LeftLowerArm,
        HumanBone::LeftHand,
        HumanBone::RightUpperArm,
        HumanBone::RightLowerArm,
        HumanBone::RightHand,
        HumanBone::LeftUpperLeg,
        HumanBone::LeftLowerLeg,
        HumanBone::LeftFoot,
        HumanBone::RightUpperLeg,
        HumanBone::RightLowerLeg,
        HumanBone::RightFoot,
        HumanBone::Neck,
    ];

    /// The bone's name in each of [`CONVENTIONS`], then other spellings seen in files (all
    /// compared after [`normalized`]).
    fn spellings(self) -> &'static [&'static str] {
        use HumanBone::*;
        match self {
            Neck => &["mixamorig:Neck", "neck", "neck", "neck_01", "spine.004"],
            Head => &["mixamorig:Head", "head", "head", "head", "spine.006"],
            LeftUpperArm => &[
                "mixamorig:LeftArm",
                "upper_arm.L",
                "leftUpperArm",
                "upperarm_l",
            ],
            LeftLowerArm => &[
                "mixamorig:LeftForeArm",
                "forearm.L",
                "leftLowerArm",
                "lowerarm_l",
                "lower_arm.L",
            ],
            LeftHand => &["mixamorig:LeftHand", "hand.L", "leftHand", "hand_l"],
            RightUpperArm => &[
                "mixamorig:RightArm",
                "upper_arm.R",
                "rightUpperArm",
                "upperarm_r",
            ],
            RightLowerArm => &[
                "mixamorig:RightForeArm",
                "forearm.R",
                "rightLowerArm",
                "lowerarm_r",
                "lower_arm.R",
            ],
            RightHand => &["mixamorig:RightHand", "hand.R", "rightHand", "hand_r"],
            LeftUpperLeg => &[
                "mixamorig:LeftUpLeg",
                "thigh.L",
                "leftUpperLeg",
                "thigh_l",
                "upper_leg.L",
            ],
            LeftLowerLeg => &[
                "mixamorig:LeftLeg",
                "shin.L",
                "leftLowerLeg",
                "calf_l",
                "lower_leg.L",
            ],
            LeftFoot => &["mixamorig:LeftFoot", "foot.L", "leftFoot", "foot_l"],
            RightUpperLeg => &[
                "mixamorig:RightUpLeg",
                "thigh.R",
                "rightUpperLeg",
                "thigh_r",
                "upper_leg.R",
            ],
            RightLowerLeg => &[
                "mixamorig:RightLeg",
                "shin.R",
                "rightLowerLeg",
                "calf_r",
                "lower_leg.R",
            ],
            RightFoot => &["mixamorig:RightFoot", "foot.R", "rightFoot", "foot_r"],
        }
    }

    /// The bone's name in each convention, for messages: `Mixamo "mixamorig:LeftForeArm", …`.
    #[must_use]
    pub fn tried(self) -> String {
        let names: Vec<String> = (CONVENTIONS.iter().zip(self.spellings()))
            .map(|(convention, name)| format!("{convention} {name:?}"))
            .collect();
        names.join(", ")
    }

    /// Whether a node called `name` is this bone, in any convention.
    #[must_use]
    pub fn is_named(self, name: &str) -> bool {
        let name = normalized(name);
        self.spellings().iter().any(|s| normalized(s) == name)
    }

    /// The bone's name in its first convention, normalized, for nearest-name suggestions.
    pub(super) fn normalized_spellings(self) -> impl Iterator<Item = String> {
        self.spellings().iter().map(|s| normalized(s))
    }
}

/// A node name as the conventions are compared: lower case, without a namespace (`mixamorig:`,
/// `mixamorig1:`, `Armature|`), a Rigify deform prefix (`DEF-`), or Mixamo's prefix where an
/// exporter replaced its colon (`mixamorig_`), and with `.`, `-` and spaces as `_`.
#[must_use]
pub fn normalized(name: &str) -> String {
    let lower = name.to_lowercase();
    let mut rest = lower.rsplit([':', '|']).next().unwrap_or(&lower);
    for prefix in ["def-", "def_", "def."] {
        if let Some(stripped) = rest.strip_prefix(prefix) {
            rest = stripped;
        }
    }
    if let Some(stripped) = rest.strip_prefix("mixamorig") {
        let stripped = stripped.trim_start_matches(|c: char| c.is_ascii_digit());
        if let Some(stripped) = stripped.strip_prefix('_') {
            rest = stripped;
        }
    }
    rest.replace(['.', '-', ' '], "_")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_convention_names_the_bones() {
        for (name, bone) in [
            ("mixamorig:LeftForeArm", HumanBone::LeftLowerArm),
            ("mixamorig1:LeftForeArm", HumanBone::LeftLowerArm),
            ("mixamorig_LeftLeg", HumanBone::LeftLowerLeg),
            ("LeftUpLeg", HumanBone::LeftUpperLeg),
            ("forearm.L", HumanBone::LeftLowerArm),
            ("DEF-forearm.L", HumanBone::LeftLowerArm),
            ("forearm_l", HumanBone::LeftLowerArm),
            ("lower_arm.R", HumanBone::RightLowerArm),
            ("leftLowerArm", HumanBone::LeftLowerArm),
            ("lowerarm_l", HumanBone::LeftLowerArm),
            ("calf_r", HumanBone::RightLowerLeg),
            ("DEF-spine.006", HumanBone::Head),
            ("Armature|head", HumanBone::Head),
        ] {
            assert!(bone.is_named(name), "{name} is {bone:?}");
            let others = HumanBone::ALL.into_iter().filter(|&b| b != bone);
            for other in others {
                assert!(!other.is_named(name), "{name} is not {other:?}");
            }
        }
        for name in [
            "ORG-forearm.L",
            "MCH-forearm.L",
            "forearm",
            "LeftForeArmTwist",
        ] {
            assert!(
                HumanBone::ALL.iter().all(|b| !b.is_named(name)),
                "{name} is no bone of the preset's"
            );
        }
    }

    #[test]
    fn the_message_lists_every_convention() {
        let tried = HumanBone::LeftLowerArm.tried();
        for part in [
            "Mixamo \"mixamorig:LeftForeArm\"",
            "Blender / Rigify \"forearm.L\"",
            "VRM 1.0 \"leftLowerArm\"",
            "Unreal mannequin \"lowerarm_l\"",
        ] {
            assert!(tried.contains(part), "{tried}");
        }
    }
}
