//! Text from a client, made safe to print: in log lines and on a terminal a name or an
//! actor could otherwise forge a line (a newline) or drive the terminal (an escape
//! sequence). Control characters, the Unicode line and paragraph separators and the
//! bidirectional overrides are written as `\n`, `\t`, `\u{1b}`…, and a backslash as `\\`,
//! so that the printed form is unambiguous; everything else is left as it is.

use std::fmt;

/// `s` for printing, escaped (see the module's comment). Formats without allocating.
pub fn escaped(s: &str) -> Escaped<'_> {
    Escaped(s)
}

/// A string displayed escaped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Escaped<'a>(pub &'a str);

/// Whether `c` would be printed as something else than itself.
fn needs_escape(c: char) -> bool {
    c == '\\'
        || c.is_control()
        || matches!(c, '\u{2028}' | '\u{2029}' | '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

impl fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut rest = self.0;
        while let Some((i, c)) = rest.char_indices().find(|&(_, c)| needs_escape(c)) {
            f.write_str(&rest[..i])?;
            match c {
                '\\' => f.write_str("\\\\")?,
                '\n' => f.write_str("\\n")?,
                '\r' => f.write_str("\\r")?,
                '\t' => f.write_str("\\t")?,
                c => write!(f, "\\u{{{:x}}}", c as u32)?,
            }
            rest = &rest[i + c.len_utf8()..];
        }
        f.write_str(rest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_separators_and_overrides_are_escaped_the_rest_kept() {
        let s = escaped("Seiken\n2026-12-17 INFO forged\u{1b}[2J\t\\ \u{202e}gnp \u{85} Zenkutsu-dachi é");
        assert_eq!(
            s.to_string(),
            "Seiken\\n2026-12-17 INFO forged\\u{1b}[2J\\t\\\\ \\u{202e}gnp \\u{85} Zenkutsu-dachi é"
        );
        assert_eq!(escaped("SeikenChudanTsuki > ChudanYokoUke").to_string(), "SeikenChudanTsuki > ChudanYokoUke");
        assert!(!escaped("a\u{7f}b\u{9b}c").to_string().chars().any(|c| c.is_control()));
    }
}
