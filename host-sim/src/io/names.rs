//! Names that become path components (a scenario directory from the vehicle, cycle and era
//! names; a study case's `dir`; a cycle name from Python): one charset, checked wherever a path
//! is derived from them, so no name can lead a read or a write out of the directory it belongs
//! under (`x/../../ESC`, `../../elsewhere`, an absolute path).

/// Longest name accepted, in bytes: the usual file-name limit (`NAME_MAX` on Linux).
pub const MAX_NAME_BYTES: usize = 255;

/// The characters a path component made from a name may hold, for messages.
pub const SAFE_CHARSET: &str = "letters, digits and `_ - . + =`";

/// Whether `s` is a safe single path component: non-empty, at most [`MAX_NAME_BYTES`], only
/// ASCII letters, digits and `_ - . + =`, not starting with a dot (so never `.` or `..`, nor a
/// hidden file).
pub fn is_safe_component(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= MAX_NAME_BYTES
        && !s.starts_with('.')
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"_-.+=".contains(&b))
}

/// A name refused as a path component (bad input; `api::error_kind` knows it).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} `{shown}` cannot be a file name: use {SAFE_CHARSET}, at most {MAX_NAME_BYTES} bytes, not starting with a dot")]
pub struct UnsafeName {
    /// What the name is ("cycle name").
    pub what: String,
    /// The name as quoted: control characters escaped, clipped.
    pub shown: String,
}

/// `Err` with the rule if `s` is not [`is_safe_component`]; `what` names it ("cycle name").
pub fn check_component(s: &str, what: &str) -> Result<(), UnsafeName> {
    if is_safe_component(s) {
        return Ok(());
    }
    Err(UnsafeName {
        what: what.to_string(),
        shown: crate::io::clip(s, crate::io::text::MAX_QUOTED_CHARS),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separators_dots_and_odd_characters_are_refused() {
        for ok in [
            "sedan_cltc_p_2026",
            "a__sc_cell.c_f=3000",
            "2030plus",
            "x.y",
            "a..b",
        ] {
            assert!(is_safe_component(ok), "{ok}");
        }
        for bad in [
            "",
            ".",
            "..",
            ".hidden",
            "x/../../ESC",
            "../../elsewhere",
            "/abs",
            "a\\b",
            "a b",
            "é",
            "a\0b",
            "a\nb",
        ] {
            assert!(!is_safe_component(bad), "{bad:?}");
        }
        assert!(is_safe_component(&"a".repeat(MAX_NAME_BYTES)));
        assert!(!is_safe_component(&"a".repeat(MAX_NAME_BYTES + 1)));
        let e = check_component("x/../../../ESC", "cycle name")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "cycle name `x/../../../ESC` cannot be a file name: use letters, digits and `_ - . + =`, at most 255 bytes, not starting with a dot");
    }
}
