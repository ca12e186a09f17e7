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
    /// `///` lines for a schema comment. Leading whitespace is dropped and code fences are
    /// broken so rustdoc never mistakes schema prose for a doctest.
    pub fn doc(&mut self, text: Option<&str>) {
        let Some(text) = text else { return };
        for l in text.lines() {
            let l = l.trim().replace("```", "`\u{200b}``");
            if l.is_empty() {
                self.line("///");
            } else {
                self.line(&format!("/// {l}"));
            }
        }
    }
    pub fn into_string(self) -> String {
        self.buf
    }
}
