//! A tiny indenting line writer for the emitter.

#[derive(Debug, Default)]
pub struct Out {
    buf: String,
    indent: usize,
}

impl Out {
    pub fn line(&mut self, s: &str) {
        if !s.is_empty() {
            for _ in 0..self.indent {
                self.buf.push_str("    ");
            }
            self.buf.push_str(s);
        }
        self.buf.push('\n');
    }
    /// A line that opens a block: later lines are indented one more level.
    pub fn open(&mut self, s: &str) {
        self.line(s);
        self.indent += 1;
    }
    /// A line that closes a block.
    pub fn close(&mut self, s: &str) {
        self.indent = self.indent.saturating_sub(1);
        self.line(s);
    }
    /// `///` lines for a schema comment. Schema comments are prose, not markdown: leading
    /// whitespace is dropped and code fences broken (so rustdoc never finds a doctest), and
    /// brackets and angle brackets are escaped (so `x[i]` and `Vec<T>` are not read as links
    /// or HTML). Blank lines before and after the text are dropped, and a comment with no text
    /// at all (`//` alone, `/**/`) emits nothing: an empty `///` fails `clippy::empty_docs`.
    ///
    /// Returns whether it wrote anything, so the caller can write a generated line instead.
    pub fn doc(&mut self, text: Option<&str>) -> bool {
        let Some(text) = text else { return false };
        let lines: Vec<&str> = text.lines().collect();
        let Some(first) = lines.iter().position(|l| !l.trim().is_empty()) else {
            return false;
        };
        let last = lines
            .iter()
            .rposition(|l| !l.trim().is_empty())
            .unwrap_or(first);
        for l in &lines[first..=last] {
            let mut l = l.trim().replace("```", "`\u{200b}``").replace('\\', "\\\\");
            for c in ['[', ']', '<', '>'] {
                l = l.replace(c, &format!("\\{c}"));
            }
            if l.is_empty() {
                self.line("///");
            } else {
                self.line(&format!("/// {l}"));
            }
        }
        true
    }
    pub fn into_string(self) -> String {
        self.buf
    }
}
