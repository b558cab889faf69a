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

/// Longest line of an error message, in characters: a multi-problem message has short lines,
/// a longer one quotes input (a 100 KB argument, a file's 100 KB line).
pub const MAX_MESSAGE_LINE_CHARS: usize = 1000;

/// An error message as printed: every occurrence of an input longer than [`MAX_QUOTED_CHARS`]
/// (the command-line arguments) clipped to it, then every line escaped and clipped to
/// [`MAX_MESSAGE_LINE_CHARS`]. Whatever the message quotes, it stays a few KB at most.
pub fn clip_message(msg: &str, inputs: &[String]) -> String {
    let mut long: Vec<&String> = inputs
        .iter()
        .filter(|a| a.chars().count() > MAX_QUOTED_CHARS)
        .collect();
    // the longest first: an argument that contains a shorter one is replaced whole
    long.sort_by_key(|a| std::cmp::Reverse(a.len()));
    let mut m = msg.to_string();
    for a in long {
        if m.contains(a.as_str()) {
            m = m.replace(a.as_str(), &clip(a, MAX_QUOTED_CHARS));
        }
    }
    let lines: Vec<String> = m
        .split('\n')
        .map(|l| clip(l, MAX_MESSAGE_LINE_CHARS))
        .collect();
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_quote_long_inputs_clipped() {
        let arg = "y".repeat(100_000);
        let msg = format!("error: --sc {arg}: not NsXpY\ncause: `{arg}`\nshort line");
        let out = clip_message(&msg, &["sedan".into(), arg.clone()]);
        assert!(out.len() < 400, "{}", out.len());
        assert_eq!(out.lines().count(), 3);
        assert!(out.contains(&format!(
            "--sc {}… (100000 bytes): not NsXpY",
            "y".repeat(80)
        )));
        assert!(out.ends_with("\nshort line"));
        // a long line that is no argument (a file's content) is cut at the line limit
        let line = "z".repeat(5000);
        let out = clip_message(&line, &[]);
        assert_eq!(
            out,
            format!("{}… (5000 bytes)", "z".repeat(MAX_MESSAGE_LINE_CHARS))
        );
        assert_eq!(clip_message("a\tb \u{1b}[2J", &[]), "a\\tb \\u{1b}[2J");
    }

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
