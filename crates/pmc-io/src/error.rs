use std::path::{Path, PathBuf};

/// An I/O error that always names the file and the problem in one line.
#[derive(Debug, thiserror::Error)]
#[error("{}: {msg}", path.display())]
pub struct Error {
    pub path: PathBuf,
    pub msg: String,
}

/// The longest message kept, in characters: messages quote pieces of the input, which may be long.
const MAX_MESSAGE_CHARS: usize = 400;

impl Error {
    /// An error about `path`. The message is kept on one line and short whatever input text it
    /// quotes: control characters (a newline in an NPY header, say) are written as escapes, and
    /// a message longer than 400 characters is cut with an ellipsis.
    pub fn new(path: impl AsRef<Path>, msg: impl Into<String>) -> Error {
        Error { path: path.as_ref().to_path_buf(), msg: one_line(msg.into()) }
    }
}

fn one_line(msg: String) -> String {
    if msg.chars().all(|c| !c.is_control()) && msg.len() <= MAX_MESSAGE_CHARS {
        return msg;
    }
    let mut out = String::with_capacity(msg.len().min(4 * MAX_MESSAGE_CHARS));
    let mut n = 0;
    for c in msg.chars() {
        if n >= MAX_MESSAGE_CHARS {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
        n += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_quoting_input_stay_on_one_short_line() {
        let e = Error::new("k.npy", "bad NPY shape '\u{1}\0\n(3,\r4)'");
        assert_eq!(e.to_string().lines().count(), 1);
        assert_eq!(e.msg, r"bad NPY shape '\u{1}\0\n(3,\r4)'");
        let e = Error::new("a.csv", "x".repeat(10_000));
        assert_eq!(e.msg.chars().count(), MAX_MESSAGE_CHARS + 3);
        assert!(e.msg.ends_with("..."));
        let plain = "row 3: expected 5 cells, got 4";
        assert_eq!(Error::new("a.csv", plain).msg, plain);
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// Adds the file name to lower-level errors.
pub(crate) trait Context<T> {
    fn ctx(self, path: &Path) -> Result<T>;
}

impl<T, E: std::fmt::Display> Context<T> for std::result::Result<T, E> {
    fn ctx(self, path: &Path) -> Result<T> {
        self.map_err(|e| Error::new(path, e.to_string()))
    }
}
