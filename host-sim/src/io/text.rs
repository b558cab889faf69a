//! Text from input shown in messages and listings: control characters escaped (a file's
//! `\x1b[2J` must not drive the terminal) and long values clipped (an error must not echo
//! 100 KB of input).

/// Most characters of an input value an error message quotes.
pub const MAX_QUOTED_CHARS: usize = 80;

/// `s` with every control character (C0, DEL, C1) written as an escape (`\u{1b}`, `\n`), so it
/// prints as inert text.
pub fn escape_controls(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// `s` escaped ([`escape_controls`]) and cut to `max_chars` characters, with the length of
/// the whole when cut: `abc… (100000 bytes)`.
pub fn clip(s: &str, max_chars: usize) -> String {
    let shown = escape_controls(s);
    match shown.char_indices().nth(max_chars) {
        Some((i, _)) => format!("{}… ({} bytes)", &shown[..i], s.len()),
        None => shown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_are_escaped_and_long_text_is_clipped() {
        assert_eq!(
            escape_controls("a\u{1b}[2Jb\n\u{9b}c"),
            "a\\u{1b}[2Jb\\n\\u{9b}c"
        );
        assert_eq!(escape_controls("plain é ✓"), "plain é ✓");
        assert_eq!(clip("abcdef", 3), "abc… (6 bytes)");
        assert_eq!(clip("abc", 3), "abc");
        let long = "x".repeat(100_000);
        assert!(clip(&long, MAX_QUOTED_CHARS).len() < 120);
    }
}
