//! Line-level edits of a text input (a scenario, a positions file).

use proptest::prelude::*;

/// One edit of a text's lines; the line index is taken modulo the number of lines.
#[derive(Debug, Clone)]
pub enum LineEdit {
    Drop(usize),
    Repeat(usize),
    /// Swap the line with the next one (the last with the first).
    SwapWithNext(usize),
}

/// One line edit of any kind.
pub fn line_edit() -> impl Strategy<Value = LineEdit> {
    prop_oneof![
        any::<usize>().prop_map(LineEdit::Drop),
        any::<usize>().prop_map(LineEdit::Repeat),
        any::<usize>().prop_map(LineEdit::SwapWithNext),
    ]
}

/// Applies `edit` to `text`; every line of the result ends with a newline.
pub fn apply_line_edit(text: &str, edit: &LineEdit) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    if lines.is_empty() {
        return text.to_string();
    }
    let n = lines.len();
    match *edit {
        LineEdit::Drop(i) => drop(lines.remove(i % n)),
        LineEdit::Repeat(i) => lines.insert(i % n, lines[i % n]),
        LineEdit::SwapWithNext(i) => lines.swap(i % n, (i + 1) % n),
    }
    lines.iter().map(|l| format!("{l}\n")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_line_edit_does_what_it_says() {
        let t = "a\nb\nc\n";
        assert_eq!(apply_line_edit(t, &LineEdit::Drop(4)), "a\nc\n");
        assert_eq!(apply_line_edit(t, &LineEdit::Repeat(0)), "a\na\nb\nc\n");
        assert_eq!(apply_line_edit(t, &LineEdit::SwapWithNext(2)), "c\nb\na\n");
        assert_eq!(apply_line_edit("", &LineEdit::Drop(0)), "");
    }
}
