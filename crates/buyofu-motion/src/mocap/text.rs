//! A whitespace tokenizer that knows its line number, for the BVH hierarchy.
//!
//! BVH mixes free-form tokens (`{`, `OFFSET 1 2 3` over any line breaks) with line-bound
//! items (a joint name is the rest of its line and may hold spaces; each frame of MOTION is
//! one line). The cursor serves both, and every token carries its 1-based line so that
//! errors can point at it.

/// A position in a text, with its 1-based line.
#[derive(Clone)]
pub(crate) struct Cursor<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
}

impl<'a> Cursor<'a> {
    pub fn new(text: &'a str) -> Cursor<'a> {
        // A UTF-8 byte order mark is not part of the first keyword.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        Cursor { text, pos: 0, line: 1 }
    }

    fn skip_blanks(&mut self) {
        let bytes = self.text.as_bytes();
        while let Some(&b) = bytes.get(self.pos) {
            match b {
                b'\n' => {
                    self.line += 1;
                    self.pos += 1;
                }
                b' ' | b'\t' | b'\r' | b'\x0c' | b'\x0b' => self.pos += 1,
                _ => break,
            }
        }
    }

    /// The next whitespace-separated token and its line, or None at the end.
    pub fn next_token(&mut self) -> Option<(&'a str, usize)> {
        self.skip_blanks();
        let bytes = self.text.as_bytes();
        let start = self.pos;
        while let Some(&b) = bytes.get(self.pos) {
            if b.is_ascii_whitespace() {
                break;
            }
            self.pos += 1;
        }
        (self.pos > start).then(|| (&self.text[start..self.pos], self.line))
    }

    /// The rest of the current line, trimmed, and its line number; the cursor moves to the
    /// end of that line (before its newline).
    pub fn rest_of_line(&mut self) -> (&'a str, usize) {
        let rest = &self.text[self.pos..];
        let len = rest.find('\n').unwrap_or(rest.len());
        self.pos += len;
        (rest[..len].trim(), self.line)
    }

    /// The next line that is not blank, trimmed, with its number; None at the end. Starts
    /// after the current line when the cursor sits inside one.
    pub fn next_line(&mut self) -> Option<(&'a str, usize)> {
        loop {
            if self.pos >= self.text.len() {
                return None;
            }
            let rest = &self.text[self.pos..];
            let len = rest.find('\n').unwrap_or(rest.len());
            let content = rest[..len].trim();
            let line = self.line;
            self.pos += len;
            if self.pos < self.text.len() {
                // Step over the newline.
                self.pos += 1;
                self.line += 1;
            }
            if !content.is_empty() {
                return Some((content, line));
            }
        }
    }

    /// Moves to the start of the next line unless the rest of the current line is blank, in
    /// which case that blank rest is consumed: after a keyword line, frame lines begin at the
    /// next line.
    pub fn finish_line(&mut self) -> Result<(), (&'a str, usize)> {
        let (rest, line) = self.rest_of_line();
        if rest.is_empty() {
            Ok(())
        } else {
            Err((rest, line))
        }
    }

    /// The line number one past the last line of the text (for "ends too early" errors).
    pub fn end_line(&self) -> usize {
        let tail = &self.text[self.pos..];
        let newlines = tail.bytes().filter(|&b| b == b'\n').count();
        let ends_with_newline = self.text.ends_with('\n');
        self.line + newlines + usize::from(!ends_with_newline && !self.text.is_empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_carry_their_lines() {
        let mut c = Cursor::new("A b\r\n\n  c\td\n");
        assert_eq!(c.next_token(), Some(("A", 1)));
        assert_eq!(c.next_token(), Some(("b", 1)));
        assert_eq!(c.next_token(), Some(("c", 3)));
        assert_eq!(c.next_token(), Some(("d", 3)));
        assert_eq!(c.next_token(), None);
    }

    #[test]
    fn rest_of_line_keeps_inner_spaces() {
        let mut c = Cursor::new("JOINT Left Arm \n{");
        assert_eq!(c.next_token(), Some(("JOINT", 1)));
        assert_eq!(c.rest_of_line(), ("Left Arm", 1));
        assert_eq!(c.next_token(), Some(("{", 2)));
    }

    #[test]
    fn lines_skip_blanks() {
        let mut c = Cursor::new("MOTION\n\nFrames: 2\n1 2\n\n3 4");
        assert_eq!(c.next_token(), Some(("MOTION", 1)));
        assert!(c.finish_line().is_ok());
        assert_eq!(c.next_line(), Some(("Frames: 2", 3)));
        assert_eq!(c.next_line(), Some(("1 2", 4)));
        assert_eq!(c.next_line(), Some(("3 4", 6)));
        assert_eq!(c.next_line(), None);
        assert_eq!(c.end_line(), 7);
    }

    #[test]
    fn end_line_counts_a_final_newline() {
        let mut c = Cursor::new("a\nb\n");
        while c.next_line().is_some() {}
        assert_eq!(c.end_line(), 3);
    }
}
