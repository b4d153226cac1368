//! Shape names as rigs spell them: ARKit (`eyeBlinkLeft`), ICT
//! (`eyeBlink_L`), Blender (`eyeBlink.L`), lower-case (`eyeblink_l`) and
//! FACS action units (`AU45_L`), any case; VRoid's `Fcl_` names and VRM
//! presets. What a name says a shape does ([`action`]), whether it is a
//! basic shape a rig standard defines ([`is_standard`]), and the families
//! made for other uses (visemes, VRM presets, VRoid's `Fcl_` groups:
//! [`runtime_family`]) that rigs carry beside their basic shapes.

/// Which side a shape's name says, if any (the character's own side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// What a shape does, as far as finding chains goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    Blink,
    JawOpen,
    Smile,
    BrowInnerUp,
    BrowOuterUp,
    /// A whole brow up (`browUp_L`, `browRaise_L`).
    BrowUp,
    BrowDown,
}

/// Splits a name into its lower-case alphanumeric stem and the side it
/// names: suffixes `_L`, `.L`, `-l`, ` l`, `Left`, `_left`, a camel-case
/// final `L`/`R` (`eyeBlinkL`), and prefixes `L_`, `left_`, `Left`.
pub fn split_side(name: &str) -> (String, Option<Side>) {
    let alnum: String = name.chars().filter(|c| c.is_ascii_alphanumeric()).collect();
    let lower = alnum.to_ascii_lowercase();
    for (word, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(stem) = lower.strip_suffix(word).filter(|s| !s.is_empty()) {
            return (stem.to_owned(), Some(side));
        }
        if let Some(stem) = lower.strip_prefix(word).filter(|s| !s.is_empty()) {
            return (stem.to_owned(), Some(side));
        }
    }
    let chars: Vec<char> = name.chars().collect();
    let n = chars.len();
    let side_of = |c: char| match c.to_ascii_lowercase() {
        'l' => Some(Side::Left),
        'r' => Some(Side::Right),
        _ => None,
    };
    if n >= 3 {
        // `_L`, `.l`, `-R`, ` r` at the end.
        if matches!(chars[n - 2], '_' | '.' | '-' | ' ')
            && let Some(s) = side_of(chars[n - 1])
        {
            return (lower[..lower.len() - 1].to_owned(), Some(s));
        }
        // `L_`, `r.` at the start.
        if matches!(chars[1], '_' | '.' | '-' | ' ')
            && let Some(s) = side_of(chars[0])
        {
            return (lower[1..].to_owned(), Some(s));
        }
        // camelCase `eyeBlinkL`.
        if chars[n - 1].is_ascii_uppercase()
            && chars[n - 2].is_ascii_lowercase()
            && let Some(s) = side_of(chars[n - 1])
        {
            return (lower[..lower.len() - 1].to_owned(), Some(s));
        }
    }
    (lower, None)
}

/// What a shape's stem says it does. Besides ARKit, ICT, Blender and FACS
/// names, VRoid's fixed `Fcl_` names: `Fcl_EYE_Close_L` (a wink) and
/// `Fcl_EYE_Joy_L` (a closed happy eye) close the lid as a blink does,
/// `Fcl_MTH_A` opens the jaw, `Fcl_MTH_Joy` smiles, `Fcl_BRW_Surprised`
/// raises the brows and `Fcl_BRW_Angry` lowers them.
pub fn action(stem: &str) -> Option<Action> {
    let has = |words: &[&str]| words.iter().any(|w| stem.contains(w));
    let is = |words: &[&str]| words.contains(&stem);
    if let Some(rest) = stem.strip_prefix("fcl") {
        return match rest {
            "eyeclose" | "eyejoy" => Some(Action::Blink),
            "mtha" => Some(Action::JawOpen),
            "mthjoy" | "mthfun" => Some(Action::Smile),
            "brwsurprised" | "brwfun" => Some(Action::BrowUp),
            "brwangry" => Some(Action::BrowDown),
            _ => None,
        };
    }
    if has(&["blink", "eyeclose", "eyesclose", "closeeye", "lidclose", "wink"]) || is(&["au45", "au43"]) {
        Some(Action::Blink)
    } else if has(&["jawopen", "mouthopen", "jawdrop", "openjaw"]) || is(&["au26", "au27"]) {
        Some(Action::JawOpen)
    } else if has(&["smile", "lipcornerpull", "mouthcornerup"]) || is(&["au12", "au13"]) {
        Some(Action::Smile)
    } else if has(&["browinnerup", "innerbrowraise", "browinnerraise", "innerbrowup"]) || is(&["au1", "au01"]) {
        Some(Action::BrowInnerUp)
    } else if has(&["browouterup", "outerbrowraise", "browouterraise", "outerbrowup"]) || is(&["au2", "au02"]) {
        Some(Action::BrowOuterUp)
    } else if has(&["browup", "browsup", "browraise", "browsraise"]) {
        Some(Action::BrowUp)
    } else if has(&["browdown", "browlower", "browsdown", "frownbrow"]) || is(&["au4", "au04"]) {
        Some(Action::BrowDown)
    } else {
        None
    }
}

/// What a VRM preset (0.x or 1.0) does, where it tells a chain: `a`/`aa`
/// opens the jaw, `joy`/`happy` smiles, `surprised` raises the brows,
/// `angry` lowers them (blinks are named as blinks already).
pub fn vrm_action(stem: &str) -> Option<Action> {
    match stem {
        "a" | "aa" => Some(Action::JawOpen),
        "joy" | "happy" => Some(Action::Smile),
        "surprised" | "surprise" => Some(Action::BrowUp),
        "angry" => Some(Action::BrowDown),
        _ => None,
    }
}

/// Stems (lower case, side removed) of the shapes rig standards define:
/// ARKit's 52 (ICT-FaceKit's are the same, with `_L`/`_R`), and common
/// extras (`mouthWide`, `browUp`).
const STANDARD_STEMS: &[&str] = &[
    "eyeblink",
    "eyelookdown",
    "eyelookin",
    "eyelookout",
    "eyelookup",
    "eyesquint",
    "eyewide",
    "jawforward",
    "jawleft",
    "jawright",
    "jawopen",
    "mouthclose",
    "mouthfunnel",
    "mouthpucker",
    "mouthleft",
    "mouthright",
    "mouthsmile",
    "mouthfrown",
    "mouthdimple",
    "mouthstretch",
    "mouthrolllower",
    "mouthrollupper",
    "mouthshruglower",
    "mouthshrugupper",
    "mouthpress",
    "mouthlowerdown",
    "mouthupperup",
    "browdown",
    "browinnerup",
    "browouterup",
    "cheekpuff",
    "cheeksquint",
    "nosesneer",
    "tongueout",
    "mouthwide",
    "browup",
    "pupildilate",
    "cheekraiser",
];

/// Whether a shape's name is one a rig standard defines (ARKit, ICT,
/// FACS action units, the actions [`action`] knows): a basic shape, not a
/// blend made for a runtime (visemes, VRM presets).
pub fn is_standard(name: &str) -> bool {
    if runtime_family(name).is_some() {
        return false;
    }
    let (stem, _) = split_side(name);
    // `jawLeft`, `mouthRight`: the side is the motion, not a side of the face.
    let whole: String = name.chars().filter(char::is_ascii_alphanumeric).collect::<String>().to_ascii_lowercase();
    STANDARD_STEMS.contains(&stem.as_str())
        || STANDARD_STEMS.contains(&whole.as_str())
        || action(&stem).is_some()
        || (stem.len() >= 3 && stem.starts_with("au") && stem[2..].chars().all(|c| c.is_ascii_digit()))
}

/// Visemes as Oculus, Ready Player Me and Reallusion name them (after a
/// `viseme_`, `v_` or `visemes.` prefix).
const VISEMES: &[&str] = &[
    "sil",
    "pp",
    "ff",
    "th",
    "dd",
    "kk",
    "ch",
    "ss",
    "nn",
    "rr",
    "aa",
    "e",
    "i",
    "o",
    "u",
    "ih",
    "oh",
    "ou",
    "ee",
    "er",
    "w",
    "open",
    "explosive",
    "dental",
    "tight",
    "wide",
    "affricate",
    "lip_open",
];

/// VRM 0.x and 1.0 expression presets.
const VRM_PRESETS: &[&str] = &[
    "a",
    "i",
    "u",
    "e",
    "o",
    "aa",
    "ih",
    "ou",
    "ee",
    "oh",
    "blink",
    "blink_l",
    "blink_r",
    "blinkleft",
    "blinkright",
    "joy",
    "angry",
    "sorrow",
    "fun",
    "happy",
    "sad",
    "relaxed",
    "surprised",
    "lookup",
    "lookdown",
    "lookleft",
    "lookright",
    "neutral",
];

/// The family a shape belongs to when it is made for another use than
/// expressions drawn by hand (lip sync, a runtime's presets): `viseme_*`
/// (any `viseme`/`v_` prefix, named by its prefix), `Fcl_ALL_*`,
/// `Fcl_MTH_*`, ... (VRoid's groups), or `VRM presets`. The pattern is a
/// glob where the family shares a prefix. `None` for other names.
pub fn runtime_family(name: &str) -> Option<String> {
    let lower = name.to_ascii_lowercase();
    if let Some(rest) = lower.strip_prefix("fcl_") {
        let group = rest.split('_').next().unwrap_or("");
        if !group.is_empty() && rest.len() > group.len() {
            return Some(format!("{}{}_*", &name[..4], &name[4..4 + group.len()]));
        }
    }
    for prefix in ["viseme_", "viseme.", "visemes.", "v_"] {
        if let Some(rest) = lower.strip_prefix(prefix)
            && (prefix != "v_" || VISEMES.contains(&rest))
        {
            return Some(format!("{}*", &name[..prefix.len()]));
        }
    }
    if VRM_PRESETS.contains(&lower.as_str()) {
        return Some("VRM presets".to_owned());
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_as_rigs_spell_them() {
        for (name, stem, side) in [
            ("eyeBlinkLeft", "eyeblink", Some(Side::Left)),
            ("eyeBlink_L", "eyeblink", Some(Side::Left)),
            ("eyeBlink.R", "eyeblink", Some(Side::Right)),
            ("eyeblink_l", "eyeblink", Some(Side::Left)),
            ("EyeBlinkR", "eyeblink", Some(Side::Right)),
            ("L_eyeBlink", "eyeblink", Some(Side::Left)),
            ("AU45_L", "au45", Some(Side::Left)),
            ("jawOpen", "jawopen", None),
            ("browInnerUp", "browinnerup", None),
            ("mouthSmile_R", "mouthsmile", Some(Side::Right)),
            ("cheekRaiser_left", "cheekraiser", Some(Side::Left)),
        ] {
            assert_eq!(split_side(name), (stem.to_owned(), side), "{name}");
        }
        assert_eq!(action("eyeblink"), Some(Action::Blink));
        assert_eq!(action("au45"), Some(Action::Blink));
        assert_eq!(action("jawopen"), Some(Action::JawOpen));
        assert_eq!(action("mouthsmile"), Some(Action::Smile));
        assert_eq!(action("lipcornerpuller"), Some(Action::Smile));
        assert_eq!(action("browinnerup"), Some(Action::BrowInnerUp));
        assert_eq!(action("browouterup"), Some(Action::BrowOuterUp));
        assert_eq!(action("browdown"), Some(Action::BrowDown));
        assert_eq!(action("browup"), Some(Action::BrowUp));
        assert_eq!(action("jawforward"), None);
        for (name, want, side) in [
            ("Fcl_EYE_Close_L", Action::Blink, Some(Side::Left)),
            ("Fcl_EYE_Joy_R", Action::Blink, Some(Side::Right)),
            ("Fcl_MTH_A", Action::JawOpen, None),
            ("Fcl_BRW_Angry", Action::BrowDown, None),
            ("wink_L", Action::Blink, Some(Side::Left)),
        ] {
            let (stem, s) = split_side(name);
            assert_eq!((action(&stem), s), (Some(want), side), "{name}");
        }
        assert_eq!(action(&split_side("Fcl_EYE_Iris_Hide").0), None);
        assert_eq!(action(&split_side("Fcl_EYE_Close").0), Some(Action::Blink));
        assert_eq!(action("eyelookup"), None);
        assert_eq!(vrm_action(&split_side("aa").0), Some(Action::JawOpen));
        assert_eq!(vrm_action(&split_side("Surprised").0), Some(Action::BrowUp));
        assert!(is_standard("jawRight") && is_standard("mouthLeft"));
        assert!(is_standard("mouthSmileLeft") && is_standard("AU45_L") && !is_standard("viseme_aa") && !is_standard("Fcl_MTH_A"));
        assert!(!is_standard("Fcl_EYE_Close_L") && !is_standard("blink_l") && is_standard("eyeBlink_L"));
        assert_eq!(runtime_family("viseme_CH").as_deref(), Some("viseme_*"));
        assert_eq!(runtime_family("V_Open").as_deref(), Some("V_*"));
        assert_eq!(runtime_family("Fcl_ALL_Joy").as_deref(), Some("Fcl_ALL_*"));
        assert_eq!(runtime_family("Fcl_MTH_A").as_deref(), Some("Fcl_MTH_*"));
        assert_eq!(runtime_family("blink_l").as_deref(), Some("VRM presets"));
        assert_eq!(runtime_family("mouthSmileLeft"), None);
        assert_eq!(runtime_family("v_nothing"), None);
    }
}
