//! Aligned text tables: columns as wide as their widest cell, numbers right-aligned.

use serde_json::Value;

pub struct Table {
    header: Vec<&'static str>,
    /// Per column: right-aligned (numbers) or left-aligned (text).
    right: Vec<bool>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// Columns by name; a name starting with `>` is right-aligned (the `>` is not shown).
    pub fn new(columns: &[&'static str]) -> Table {
        let right = columns.iter().map(|c| c.starts_with('>')).collect();
        let header = columns.iter().map(|c| c.trim_start_matches('>')).collect();
        Table { header, right, rows: Vec::new() }
    }

    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    pub fn rows_len(&self) -> usize {
        self.rows.len()
    }

    /// The table as text, one line per row after the header; trailing spaces trimmed.
    pub fn render(&self) -> String {
        let n = self.header.len();
        let mut width: Vec<usize> = self.header.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate().take(n) {
                width[i] = width[i].max(c.chars().count());
            }
        }
        let mut out = String::new();
        let header: Vec<String> = self.header.iter().map(|h| h.to_string()).collect();
        for r in std::iter::once(&header).chain(&self.rows) {
            let mut line = String::new();
            for (i, (&w, &right)) in width.iter().zip(&self.right).enumerate() {
                let c = r.get(i).map(String::as_str).unwrap_or("");
                let pad = w.saturating_sub(c.chars().count());
                if i > 0 {
                    line.push_str("  ");
                }
                if right {
                    line.push_str(&" ".repeat(pad));
                    line.push_str(c);
                } else {
                    line.push_str(c);
                    line.push_str(&" ".repeat(pad));
                }
            }
            out.push_str(line.trim_end());
            out.push('\n');
        }
        out
    }

    pub fn print(&self) {
        print!("{}", self.render());
    }
}

/// A JSON value as a table cell: strings bare, `null` as `-`, `[a,b]` frame ranges as `a..b`.
pub fn cell(v: &Value) -> String {
    match v {
        Value::Null => "-".into(),
        // Names, actors and labels come from clients: escaped for the terminal.
        Value::String(s) => buyofu::escape::escaped(s).to_string(),
        Value::Bool(b) => if *b { "yes" } else { "no" }.into(),
        Value::Number(n) => match n.as_f64() {
            Some(f) if n.is_f64() => format!("{f:.3}"),
            _ => n.to_string(),
        },
        Value::Array(a) if a.len() == 2 && a.iter().all(Value::is_u64) => format!("{}..{}", a[0], a[1]),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn columns_align_and_numbers_go_right() {
        let mut t = Table::new(&[">id", "name"]);
        t.row(vec!["7".into(), "Age Uke".into()]);
        t.row(vec!["1234".into(), "-".into()]);
        assert_eq!(t.render(), "  id  name\n   7  Age Uke\n1234  -\n");
        assert_eq!(cell(&json!([120, 160])), "120..160");
        assert_eq!(cell(&json!(null)), "-");
        assert_eq!(cell(&json!(0.5)), "0.500");
    }
}
