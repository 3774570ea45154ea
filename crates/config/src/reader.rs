//! Reading a TOML document with positions, collecting every error.
//!
//! serde stops at the first problem and loses the position of most of them; a user who made
//! three typos should hear about all three, each with its line. So the document is parsed into
//! toml's spanned tree and read here by hand: a [`Section`] hands out its keys one by one and,
//! when finished, reports every key nobody asked for, with a suggestion.

use std::ops::Range;
use std::path::{Path, PathBuf};

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::{ConfigError, ConfigErrors};

/// The document being read and the errors found so far.
pub(crate) struct Reader<'s> {
    file: PathBuf,
    src: &'s str,
    errors: Vec<ConfigError>,
}

impl<'s> Reader<'s> {
    pub(crate) fn new(file: &Path, src: &'s str) -> Self {
        Self {
            file: file.to_path_buf(),
            src,
            errors: Vec::new(),
        }
    }

    /// 1-based line of a byte offset.
    fn line(&self, offset: usize) -> usize {
        self.src
            .as_bytes()
            .iter()
            .take(offset.min(self.src.len()))
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    /// Records an error about `key` at `span`.
    pub(crate) fn error(&mut self, span: Range<usize>, key: &str, message: impl Into<String>) {
        let line = self.line(span.start);
        self.errors.push(ConfigError {
            file: self.file.clone(),
            line: Some(line),
            key: key.to_string(),
            message: message.into(),
        });
    }

    /// Records an error that has no position (a whole-document problem).
    pub(crate) fn error_nowhere(&mut self, key: &str, message: impl Into<String>) {
        self.errors.push(ConfigError {
            file: self.file.clone(),
            line: None,
            key: key.to_string(),
            message: message.into(),
        });
    }

    /// Records an error found in another file the config names (a take's bad cell).
    pub(crate) fn error_elsewhere(&mut self, error: ConfigError) {
        self.errors.push(error);
    }

    /// The config file, for messages that point into it from another file.
    pub(crate) fn file(&self) -> &Path {
        &self.file
    }

    /// The 1-based line of a span's start.
    pub(crate) fn line_of(&self, span: &Range<usize>) -> usize {
        self.line(span.start)
    }

    /// True when no error has been recorded.
    pub(crate) fn is_clean(&self) -> bool {
        self.errors.is_empty()
    }

    /// The errors, or `Ok` when there are none.
    pub(crate) fn finish(self) -> Result<(), ConfigErrors> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(ConfigErrors(self.errors))
        }
    }
}

/// A spanned TOML value.
pub(crate) type Value<'i> = Spanned<DeValue<'i>>;

/// Name of a value's type, for messages.
pub(crate) fn type_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// One table of the document: hands out its keys and remembers which were read.
pub(crate) struct Section<'a, 'i> {
    path: String,
    table: &'a DeTable<'i>,
    span: Range<usize>,
    seen: Vec<String>,
}

impl<'a, 'i> Section<'a, 'i> {
    /// The document's top level.
    pub(crate) fn root(table: &'a Spanned<DeTable<'i>>) -> Self {
        Self {
            path: String::new(),
            table: table.get_ref(),
            span: table.span(),
            seen: Vec::new(),
        }
    }

    /// Dotted name of a key of this table (`sequence.frames`).
    pub(crate) fn key_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    /// Where this table starts.
    pub(crate) fn span(&self) -> Range<usize> {
        self.span.clone()
    }

    /// The value of `key`, if present.
    pub(crate) fn get(&mut self, key: &str) -> Option<&'a Value<'i>> {
        let (k, v) = self.table.get_key_value(key)?;
        self.seen.push(k.get_ref().to_string());
        Some(v)
    }

    /// Every entry, in file order, each marked as read.
    pub(crate) fn entries(
        &mut self,
    ) -> Vec<(&'a Spanned<std::borrow::Cow<'i, str>>, &'a Value<'i>)> {
        let all: Vec<_> = self.table.iter().collect();
        self.seen
            .extend(all.iter().map(|(k, _)| k.get_ref().to_string()));
        all
    }

    /// A sub-table; `None` (with an error) when `key` holds something else.
    pub(crate) fn table(&mut self, r: &mut Reader<'_>, key: &str) -> Option<Section<'a, 'i>> {
        let v = self.get(key)?;
        let path = self.key_path(key);
        as_section(r, v, path)
    }

    /// An array of tables (`[[key]]`); each element must be a table.
    pub(crate) fn tables(&mut self, r: &mut Reader<'_>, key: &str) -> Vec<Section<'a, 'i>> {
        let Some(v) = self.get(key) else {
            return Vec::new();
        };
        let path = self.key_path(key);
        match v.get_ref() {
            DeValue::Array(items) => items
                .iter()
                .enumerate()
                .filter_map(|(i, item)| as_section(r, item, format!("{path}[{i}]")))
                .collect(),
            other => {
                r.error(
                    v.span(),
                    &path,
                    format!(
                        "expected an array of tables ([[{path}]]), found {}",
                        type_name(other)
                    ),
                );
                Vec::new()
            }
        }
    }

    /// A string value.
    pub(crate) fn string(
        &mut self,
        r: &mut Reader<'_>,
        key: &str,
    ) -> Option<(String, Range<usize>)> {
        let v = self.get(key)?;
        let path = self.key_path(key);
        string(r, v, &path).map(|s| (s, v.span()))
    }

    /// A float value (integers are accepted too).
    pub(crate) fn float(&mut self, r: &mut Reader<'_>, key: &str) -> Option<(f64, Range<usize>)> {
        let v = self.get(key)?;
        let path = self.key_path(key);
        float(r, v, &path).map(|f| (f, v.span()))
    }

    /// A non-negative integer value.
    pub(crate) fn count(&mut self, r: &mut Reader<'_>, key: &str) -> Option<(u64, Range<usize>)> {
        let v = self.get(key)?;
        let path = self.key_path(key);
        count(r, v, &path).map(|n| (n, v.span()))
    }

    /// An integer value, of either sign.
    pub(crate) fn integer(&mut self, r: &mut Reader<'_>, key: &str) -> Option<(i64, Range<usize>)> {
        let v = self.get(key)?;
        let path = self.key_path(key);
        integer(r, v, &path).map(|n| (n, v.span()))
    }

    /// A boolean value.
    pub(crate) fn boolean(&mut self, r: &mut Reader<'_>, key: &str) -> Option<bool> {
        let v = self.get(key)?;
        match v.get_ref() {
            DeValue::Boolean(b) => Some(*b),
            other => {
                let path = self.key_path(key);
                r.error(
                    v.span(),
                    &path,
                    format!("expected true or false, found {}", type_name(other)),
                );
                None
            }
        }
    }

    /// An array value, element by element.
    pub(crate) fn array(
        &mut self,
        r: &mut Reader<'_>,
        key: &str,
    ) -> Option<(Vec<&'a Value<'i>>, Range<usize>)> {
        let v = self.get(key)?;
        let path = self.key_path(key);
        match v.get_ref() {
            DeValue::Array(items) => Some((items.iter().collect(), v.span())),
            other => {
                r.error(
                    v.span(),
                    &path,
                    format!("expected an array, found {}", type_name(other)),
                );
                None
            }
        }
    }

    /// One of the names of `choices`, as what it means.
    pub(crate) fn choice<T: Copy>(
        &mut self,
        r: &mut Reader<'_>,
        key: &str,
        choices: &Choices<T>,
    ) -> Option<(T, Range<usize>)> {
        let (s, span) = self.string(r, key)?;
        match choices.iter().find(|(name, _)| *name == s) {
            Some((_, value)) => Some((*value, span)),
            None => {
                let path = self.key_path(key);
                r.error(span.clone(), &path, unknown_choice(&s, &names(choices)));
                None
            }
        }
    }

    /// An array of names of `choices`, each at most once, as what they mean.
    pub(crate) fn choices<T: Copy>(
        &mut self,
        r: &mut Reader<'_>,
        key: &str,
        choices: &Choices<T>,
    ) -> Option<Vec<T>> {
        let (items, _) = self.array(r, key)?;
        let path = self.key_path(key);
        let mut seen: Vec<&str> = Vec::new();
        let mut out = Vec::new();
        for item in items {
            let Some(v) = string(r, item, &path) else {
                continue;
            };
            match choices.iter().find(|(name, _)| *name == v) {
                Some((name, _)) if seen.contains(name) => {
                    r.error(item.span(), &path, format!("\"{v}\" is listed twice"));
                }
                Some((name, value)) => {
                    seen.push(name);
                    out.push(*value);
                }
                None => r.error(item.span(), &path, unknown_choice(&v, &names(choices))),
            }
        }
        Some(out)
    }

    /// Reports every key of this table that was not read, suggesting the closest known one.
    pub(crate) fn finish(self, r: &mut Reader<'_>, known: &[&str]) {
        for (k, _) in self.table.iter() {
            let name = k.get_ref();
            if self.seen.iter().any(|s| s == name.as_ref()) {
                continue;
            }
            let path = self.key_path(name);
            r.error(k.span(), &path, unknown_key(name, known));
        }
    }
}

/// The names a key accepts and what each means, in the order messages list them.
pub(crate) type Choices<T> = [(&'static str, T)];

/// The names of `choices`.
fn names<T>(choices: &Choices<T>) -> Vec<&'static str> {
    choices.iter().map(|(name, _)| *name).collect()
}

/// The table `v` (an inline table, or an element of an array of tables) as a section named
/// `path`; `None`, with an error, when `v` is something else.
pub(crate) fn as_section<'a, 'i>(
    r: &mut Reader<'_>,
    v: &'a Value<'i>,
    path: String,
) -> Option<Section<'a, 'i>> {
    match v.get_ref() {
        DeValue::Table(t) => Some(Section {
            path,
            table: t,
            span: v.span(),
            seen: Vec::new(),
        }),
        other => {
            r.error(
                v.span(),
                &path,
                format!("expected a table, found {}", type_name(other)),
            );
            None
        }
    }
}

/// "unknown key" with the closest known key, if one is close.
fn unknown_key(name: &str, known: &[&str]) -> String {
    match closest(name, known) {
        Some(k) => format!("unknown key (did you mean `{k}`?)"),
        None if known.is_empty() => "unknown key".to_string(),
        None => format!("unknown key (expected one of {})", quoted(known)),
    }
}

/// "unknown value" with the closest choice, if one is close.
pub(crate) fn unknown_choice(value: &str, choices: &[&str]) -> String {
    match closest(value, choices) {
        Some(c) => format!("unknown value \"{value}\" (did you mean \"{c}\"?)"),
        None => format!(
            "unknown value \"{value}\" (expected one of {})",
            quoted(choices)
        ),
    }
}

/// The known name closest to `name`, if any is close: within edit distance ⌊len/3⌋, or with a
/// Jaro–Winkler similarity of at least 0.85 (which catches dropped letters in long names, as
/// `smoth` for `smoothstep`).
pub(crate) fn closest<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    let limit = name.chars().count() / 3;
    known
        .iter()
        .filter(|k| {
            strsim::damerau_levenshtein(name, k) <= limit || strsim::jaro_winkler(name, k) >= 0.85
        })
        .max_by(|a, b| strsim::jaro_winkler(name, a).total_cmp(&strsim::jaro_winkler(name, b)))
        .copied()
}

fn quoted(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A string value.
pub(crate) fn string(r: &mut Reader<'_>, v: &Value<'_>, path: &str) -> Option<String> {
    match v.get_ref() {
        DeValue::String(s) => Some(s.to_string()),
        other => {
            r.error(
                v.span(),
                path,
                format!("expected a string, found {}", type_name(other)),
            );
            None
        }
    }
}

/// An integer value.
pub(crate) fn integer(r: &mut Reader<'_>, v: &Value<'_>, path: &str) -> Option<i64> {
    match v.get_ref() {
        DeValue::Integer(i) => {
            let digits = i.as_str().replace('_', "");
            match i64::from_str_radix(&digits, i.radix()) {
                Ok(n) => Some(n),
                Err(_) => {
                    r.error(
                        v.span(),
                        path,
                        format!("integer {} is out of range", i.as_str()),
                    );
                    None
                }
            }
        }
        other => {
            r.error(
                v.span(),
                path,
                format!("expected an integer, found {}", type_name(other)),
            );
            None
        }
    }
}

/// A non-negative integer value.
pub(crate) fn count(r: &mut Reader<'_>, v: &Value<'_>, path: &str) -> Option<u64> {
    let n = integer(r, v, path)?;
    match u64::try_from(n) {
        Ok(n) => Some(n),
        Err(_) => {
            r.error(
                v.span(),
                path,
                format!("expected a non-negative integer, found {n}"),
            );
            None
        }
    }
}

/// A finite number (integer or float).
pub(crate) fn float(r: &mut Reader<'_>, v: &Value<'_>, path: &str) -> Option<f64> {
    let f = match v.get_ref() {
        DeValue::Float(f) => f.as_str().replace('_', "").parse::<f64>().ok(),
        DeValue::Integer(_) => integer(r, v, path).map(|i| i as f64),
        other => {
            r.error(
                v.span(),
                path,
                format!("expected a number, found {}", type_name(other)),
            );
            return None;
        }
    };
    match f {
        Some(f) if f.is_finite() => Some(f),
        _ => {
            r.error(v.span(), path, "expected a finite number");
            None
        }
    }
}

/// The line of every key of the document (and of every element of an array, as `key[i]`).
pub(crate) fn key_lines(doc: &Spanned<DeTable<'_>>, src: &str) -> crate::KeyLines {
    let newlines: Vec<usize> = src
        .bytes()
        .enumerate()
        .filter_map(|(i, b)| (b == b'\n').then_some(i))
        .collect();
    let line = |offset: usize| newlines.partition_point(|&n| n < offset) + 1;
    let mut lines = std::collections::BTreeMap::new();
    let mut stack: Vec<(String, &Value<'_>)> = Vec::new();
    for (k, v) in doc.get_ref() {
        lines.insert(k.get_ref().to_string(), line(k.span().start));
        stack.push((k.get_ref().to_string(), v));
    }
    while let Some((path, v)) = stack.pop() {
        match v.get_ref() {
            DeValue::Table(t) => {
                for (k, v) in t {
                    let key = format!("{path}.{}", k.get_ref());
                    lines.insert(key.clone(), line(k.span().start));
                    stack.push((key, v));
                }
            }
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    let key = format!("{path}[{i}]");
                    lines.insert(key.clone(), line(item.span().start));
                    stack.push((key, item));
                }
            }
            _ => {}
        }
    }
    crate::KeyLines(lines)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_are_close_names_only() {
        let known = ["frames", "keys", "times", "easing"];
        assert_eq!(closest("frmes", &known), Some("frames"));
        assert_eq!(closest("kyes", &known), Some("keys"));
        assert_eq!(closest("colour", &known), None);
        assert_eq!(
            unknown_key("frmes", &known),
            "unknown key (did you mean `frames`?)"
        );
    }
}
