//! Where a key is in a tube file's text.
//!
//! A scanner of RON's structure (not its values): it skips whitespace,
//! line comments, nested block comments, strings (escaped and raw) and
//! character literals, and records where each key (`name:` inside
//! parentheses) and each list element starts. A path of keys and list
//! indices (`loads.forces[2].value`) then names one place in the file:
//! the key the user wrote, not a word in a comment or a string, and the
//! key of the right load, not the first key of that name.
//!
//! Enum variants and newtypes are transparent: `model: Paper((length: ..))`
//! holds `model.length`, `initial: Given((position: [..]))` holds
//! `initial.position[j]`, `velocity: Some([..])` holds `velocity[j]`.

/// A line and a column, both from 1 (columns count characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Pos {
    pub line: usize,
    pub column: usize,
}

/// One step of a path into the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Seg {
    /// A struct field, by its key.
    Key(&'static str),
    /// A list element, from 0.
    Index(usize),
}

/// A value: where it starts, its named fields and its unnamed items.
#[derive(Debug)]
struct Node {
    start: Option<Pos>,
    /// The leading word (an identifier, a number), if any.
    word: String,
    /// `(`, `[` or `{` for a group, else `' '`.
    bracket: char,
    fields: Vec<(String, Pos, Node)>,
    items: Vec<Node>,
}

impl Node {
    fn at(start: Option<Pos>) -> Self {
        Node {
            start,
            word: String::new(),
            bracket: ' ',
            fields: Vec::new(),
            items: Vec::new(),
        }
    }

    /// One step down: the field `key`'s value and its key's place, or the
    /// list element `i` and its place, through variants and newtypes.
    fn step(&self, seg: Seg) -> Option<(&Node, Pos)> {
        let mut node = self;
        loop {
            match seg {
                Seg::Key(k) => {
                    if let Some((_, at, v)) = node.fields.iter().find(|f| f.0 == k) {
                        return Some((v, *at));
                    }
                }
                Seg::Index(i) if node.bracket == '[' => {
                    let item = node.items.get(i)?;
                    return Some((item, item.start?));
                }
                Seg::Index(_) => {}
            }
            match (node.fields.is_empty(), node.items.as_slice()) {
                (true, [only]) => node = only,
                _ => return None,
            }
        }
    }
}

/// Where `path` is in `text`: the place of its deepest step the file
/// holds (a key's first character, or a list element's), and whether that
/// is the whole path (`false`: a key left to its default, or an element
/// past the end, located at the nearest enclosing key). `None`: not even
/// the first step (the position of the file's first value is then the
/// best place, see [`start`]).
pub(crate) fn locate(text: &str, path: &[Seg]) -> Option<(Pos, bool)> {
    let root = parse(text)?;
    let mut node = &root;
    let mut found = None;
    for (k, seg) in path.iter().enumerate() {
        match node.step(*seg) {
            Some((next, at)) => {
                node = next;
                found = Some((at, k + 1 == path.len()));
            }
            None => break,
        }
    }
    found
}

/// Where the file's first value starts (after a BOM, comments and blanks).
pub(crate) fn start(text: &str) -> Pos {
    parse(text)
        .and_then(|n| n.start)
        .unwrap_or(Pos { line: 1, column: 1 })
}

fn parse(text: &str) -> Option<Node> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut s = Scanner {
        chars: text.chars().peekable(),
        pos: Pos { line: 1, column: 1 },
    };
    s.value(0)
}

/// Deeper than this the scanner stops recording (the parser's own
/// recursion limit is lower, so a file that parsed never gets there).
const MAX_DEPTH: usize = 128;

struct Scanner<'a> {
    chars: std::iter::Peekable<std::str::Chars<'a>>,
    pos: Pos,
}

impl Scanner<'_> {
    fn peek(&mut self) -> Option<char> {
        self.chars.peek().copied()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.chars.next()?;
        if c == '\n' {
            self.pos.line += 1;
            self.pos.column = 1;
        } else {
            self.pos.column += 1;
        }
        Some(c)
    }

    /// The character after the next one (comments, raw strings).
    fn peek2(&self) -> Option<char> {
        let mut it = self.chars.clone();
        it.next();
        it.next()
    }

    /// Whitespace and comments.
    fn trivia(&mut self) {
        loop {
            match self.peek() {
                Some(c) if c.is_whitespace() => {
                    self.bump();
                }
                Some('/') if self.peek2() == Some('/') => {
                    while let Some(c) = self.bump() {
                        if c == '\n' {
                            break;
                        }
                    }
                }
                Some('/') if self.peek2() == Some('*') => {
                    self.bump();
                    self.bump();
                    let mut depth = 1usize;
                    while depth > 0 {
                        match self.bump() {
                            None => return,
                            Some('*') if self.peek() == Some('/') => {
                                self.bump();
                                depth -= 1;
                            }
                            Some('/') if self.peek() == Some('*') => {
                                self.bump();
                                depth += 1;
                            }
                            Some(_) => {}
                        }
                    }
                }
                _ => return,
            }
        }
    }

    /// A `"…"` string with escapes (the opening quote next).
    fn string(&mut self) {
        self.bump();
        while let Some(c) = self.bump() {
            match c {
                '\\' => {
                    self.bump();
                }
                '"' => return,
                _ => {}
            }
        }
    }

    /// A `'…'` character literal (the opening quote next).
    fn char_literal(&mut self) {
        self.bump();
        while let Some(c) = self.bump() {
            match c {
                '\\' => {
                    self.bump();
                }
                '\'' => return,
                _ => {}
            }
        }
    }

    /// `r"…"`, `r#"…"#`, … (the `#`s or the quote next, after `r`).
    fn raw_string(&mut self) {
        let mut hashes = 0;
        while self.peek() == Some('#') {
            self.bump();
            hashes += 1;
        }
        if self.peek() != Some('"') {
            return;
        }
        self.bump();
        while let Some(c) = self.bump() {
            if c == '"' {
                let mut n = 0;
                while n < hashes && self.peek() == Some('#') {
                    self.bump();
                    n += 1;
                }
                if n == hashes {
                    return;
                }
            }
        }
    }

    fn is_ident(c: char) -> bool {
        c.is_alphanumeric() || c == '_'
    }

    /// An identifier, a number or another bare word.
    fn word(&mut self) -> String {
        let mut w = String::new();
        while let Some(c) = self.peek() {
            if Self::is_ident(c) || matches!(c, '.' | '+' | '-') {
                w.push(c);
                self.bump();
            } else {
                break;
            }
        }
        w
    }

    /// One value; `None` at a closing bracket or the end.
    fn value(&mut self, depth: usize) -> Option<Node> {
        self.trivia();
        let c = self.peek()?;
        let mut node = Node::at(Some(self.pos));
        match c {
            ')' | ']' | '}' => return None,
            '(' | '[' | '{' => self.group(&mut node, depth),
            '"' => self.string(),
            '\'' => self.char_literal(),
            c if Self::is_ident(c) || matches!(c, '.' | '+' | '-') => {
                let w = self.word();
                match (w.as_str(), self.peek()) {
                    ("r", Some('#')) if self.peek2().is_some_and(Self::is_ident) => {
                        // A raw identifier, `r#name`.
                        self.bump();
                        node.word = self.word();
                        self.after_word(&mut node, depth);
                    }
                    ("r" | "br", Some('"' | '#')) => self.raw_string(),
                    ("b", Some('"')) => self.string(),
                    ("b", Some('\'')) => self.char_literal(),
                    _ => {
                        node.word = w;
                        self.after_word(&mut node, depth);
                    }
                }
            }
            _ => {
                // Anything else (a stray `:`): step over it.
                self.bump();
            }
        }
        Some(node)
    }

    /// `Name(…)`: the group belongs to the word.
    fn after_word(&mut self, node: &mut Node, depth: usize) {
        self.trivia();
        if self.peek() == Some('(') {
            self.group(node, depth);
        }
    }

    /// `(…)`, `[…]` or `{…}` (the opening bracket next): fields and items.
    fn group(&mut self, node: &mut Node, depth: usize) {
        let open = self.bump();
        node.bracket = open.unwrap_or(' ');
        if depth > MAX_DEPTH {
            self.skip_balanced();
            return;
        }
        loop {
            self.trivia();
            match self.peek() {
                None => return,
                Some(')' | ']' | '}') => {
                    self.bump();
                    return;
                }
                Some(',') => {
                    self.bump();
                    continue;
                }
                _ => {}
            }
            let before = self.pos;
            let Some(first) = self.value(depth + 1) else {
                continue;
            };
            let key_at = first.start.unwrap_or(before);
            self.trivia();
            if self.peek() == Some(':') {
                self.bump();
                let value = self.value(depth + 1).unwrap_or(Node::at(None));
                if open == Some('(') && first.fields.is_empty() && first.items.is_empty() {
                    node.fields.push((first.word, key_at, value));
                } else {
                    // A map entry: its value is the item.
                    node.items.push(value);
                }
            } else {
                node.items.push(first);
            }
            if self.pos == before {
                // Cannot happen on a file that parsed; never loop.
                self.bump();
            }
        }
    }

    /// Past the matching closing bracket (the opening one consumed).
    fn skip_balanced(&mut self) {
        let mut depth = 1usize;
        while depth > 0 {
            self.trivia();
            match self.peek() {
                None => return,
                Some('(' | '[' | '{') => {
                    self.bump();
                    depth += 1;
                }
                Some(')' | ']' | '}') => {
                    self.bump();
                    depth -= 1;
                }
                Some('"') => self.string(),
                Some('\'') => self.char_literal(),
                Some(_) => {
                    self.bump();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Seg::{Index, Key};

    fn at(text: &str, path: &[Seg]) -> Option<(usize, usize, bool)> {
        locate(text, path).map(|(p, exact)| (p.line, p.column, exact))
    }

    #[test]
    fn keys_in_comments_and_strings_are_not_keys() {
        let text = "// dt: 1.0 in a line comment\n\
                    (\n\
                    /* integrator: (dt: 2.0), /* nested: */ dt: 3.0 */\n\
                    name: \"dt: 4.0 \\\" dt: 5.0\",\n\
                    raw: r##\"dt: \"# dt: 6\"##,\n\
                    c: 'd', q: '\\'',\n\
                    integrator: (beta1: 0.5, dt: 0.0),\n\
                    )";
        assert_eq!(
            at(text, &[Key("integrator"), Key("dt")]),
            Some((7, 26, true))
        );
        assert_eq!(at(text, &[Key("q")]), Some((6, 9, true)));
        assert_eq!(at(text, &[Key("raw")]), Some((5, 1, true)));
    }

    #[test]
    fn paths_go_through_variants_newtypes_and_lists() {
        let text = "(\n    model: Paper((length: 1.0)),\n    loads: (forces: [\n        (s: 1.0, value: (0.0, 0.0, 0.0)),\n        (s: 2.0, value: (0.0, 0.0, 0.0)),\n    ]),\n    initial: Given((velocity: Some([((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]))),\n    rest: r#Straight(origin: (0.0, 0.0, 0.0)),\n)";
        assert_eq!(
            at(text, &[Key("model"), Key("length")]),
            Some((2, 19, true))
        );
        assert_eq!(
            at(text, &[Key("loads"), Key("forces"), Index(1), Key("s")]),
            Some((5, 10, true))
        );
        assert_eq!(
            at(text, &[Key("loads"), Key("forces"), Index(1)]),
            Some((5, 9, true))
        );
        assert_eq!(
            at(text, &[Key("initial"), Key("velocity"), Index(0)]),
            Some((7, 37, true))
        );
        assert_eq!(at(text, &[Key("rest"), Key("origin")]), Some((8, 22, true)));
        // A key left to its default: the nearest enclosing key, not exact.
        assert_eq!(
            at(text, &[Key("loads"), Key("gravity")]),
            Some((3, 5, false))
        );
        assert_eq!(
            at(text, &[Key("loads"), Key("forces"), Index(7)]),
            Some((3, 13, false))
        );
        assert_eq!(at(text, &[Key("supports")]), None);
    }

    #[test]
    fn a_byte_order_mark_is_not_a_column() {
        let text = "\u{feff}(elements: 0)";
        assert_eq!(at(text, &[Key("elements")]), Some((1, 2, true)));
        assert_eq!(start(text), Pos { line: 1, column: 1 });
    }

    #[test]
    fn a_deep_or_broken_text_ends() {
        // Deeper than the scanner records, unbalanced, unterminated: it
        // stops at the end of the text.
        let deep = format!("(a: {}1{})", "[".repeat(10_000), "]".repeat(10_000));
        assert_eq!(at(&deep, &[Key("a")]), Some((1, 2, true)));
        for broken in [
            "(a: \"open",
            "(a: /* open",
            "(a: [(",
            "(a: r#\"x",
            ")))",
            ":::",
        ] {
            let _ = at(broken, &[Key("a"), Key("b")]);
        }
    }
}

#[cfg(test)]
mod asset_tests {
    use super::*;
    use Seg::Key;

    fn assets() -> Vec<String> {
        let dir = format!("{}/../../assets", env!("CARGO_MANIFEST_DIR"));
        let mut out = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.to_string_lossy().ends_with(".tube.ron") {
                out.push(std::fs::read_to_string(path).unwrap());
            }
        }
        assert!(out.len() >= 3);
        out
    }

    #[test]
    fn every_assets_keys_are_where_the_text_has_them() {
        for text in assets() {
            for path in [
                &[Key("model"), Key("length")][..],
                &[Key("model"), Key("density")],
                &[Key("elements")],
                &[Key("rest")],
                &[Key("supports"), Seg::Index(0), Key("node")],
                &[Key("integrator"), Key("dt")],
                &[Key("output"), Key("steps")],
                &[Key("output"), Key("csv"), Seg::Index(1)],
            ] {
                let (p, exact) = locate(&text, path).expect("located");
                assert!(exact, "{path:?}");
                let at: String = text
                    .lines()
                    .nth(p.line - 1)
                    .unwrap()
                    .chars()
                    .skip(p.column - 1)
                    .collect();
                let want = match path.last() {
                    Some(Key(k)) => k.to_string(),
                    _ => "\"".into(),
                };
                assert!(at.starts_with(&want), "{path:?} at {p:?}: {at}");
            }
        }
    }

    #[test]
    fn mangled_texts_never_panic_or_hang() {
        // Deterministic mutations of the assets with RON's structural
        // characters: the scanner ends on every one (it moves on at least
        // one character a step).
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let marks = [
            '(', ')', '[', ']', '{', '}', ':', ',', '"', '\'', '/', '*', 'r', '#', '\\', '\n',
        ];
        for text in assets() {
            for _ in 0..300 {
                let mut chars: Vec<char> = text.chars().collect();
                for _ in 0..1 + next() % 8 {
                    let at = (next() % chars.len() as u64) as usize;
                    match next() % 3 {
                        0 => {
                            chars.remove(at);
                        }
                        1 => chars.insert(at, marks[(next() % marks.len() as u64) as usize]),
                        _ => chars[at] = marks[(next() % marks.len() as u64) as usize],
                    }
                }
                let mangled: String = chars.into_iter().collect();
                let _ = locate(
                    &mangled,
                    &[Key("loads"), Key("forces"), Seg::Index(0), Key("s")],
                );
                let _ = start(&mangled);
            }
        }
    }
}
