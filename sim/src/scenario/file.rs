//! Reading a scenario or vehicle file: a regular file of bounded size in UTF-8, TOML with spans, typed tables.

use super::*;

// ---------------------------------------------------------------- reading

/// Reads a scenario or vehicle file: a regular file (not a FIFO, device or
/// directory; a symlink to one is followed and checked), at most
/// [`MAX_FILE_BYTES`], valid UTF-8. `what` names it in the message.
pub fn read_text(path: &Path, what: &str) -> Result<String, String> {
    use std::os::unix::fs::OpenOptionsExt;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{what} {} is not a regular file ({})", path.display(), file_kind(&meta)));
    }
    // O_NONBLOCK: a FIFO swapped in after the check does not block the open.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    let meta = f.metadata().map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{what} {} is not a regular file ({})", path.display(), file_kind(&meta)));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!("{what} {} is {} bytes, more than the limit of {MAX_FILE_BYTES} bytes (1 MiB)", path.display(), meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(format!("{what} {} grew beyond the limit of {MAX_FILE_BYTES} bytes while being read", path.display()));
    }
    String::from_utf8(bytes).map_err(|e| {
        let ok = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let ok = std::str::from_utf8(ok).unwrap_or_default();
        let (l, c) = line_col(ok, ok.len());
        format!("{what} {}: line {l}, column {c}: invalid UTF-8 (byte 0x{:02x})", path.display(), e.as_bytes()[ok.len()])
    })
}

pub(super) fn file_kind(m: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = m.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a named pipe"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// TOML text → a table, with line and column for a syntax error.
pub(super) fn parse_table<'a>(text: &'a str, source: &str) -> Result<(toml::Table, toml_edit::ImDocument<&'a str>), ScenarioError> {
    let syntax = |at: Option<usize>, m: String| ScenarioError::new(source, at.map(|a| line_col(text, a)), "", format!("TOML syntax: {m}"));
    // TOML forbids control characters other than tab outside strings too; name them.
    if let Some((i, c)) = text.char_indices().find(|(_, c)| c.is_control() && !matches!(c, '\t' | '\n' | '\r')) {
        return Err(syntax(Some(i), format!("control character {} is not allowed", c.escape_default())));
    }
    let doc = toml_edit::ImDocument::parse(text).map_err(|e| {
        let m = e.message().trim().to_string();
        syntax(e.span().map(|s| s.start), if m.is_empty() { "invalid TOML".into() } else { show(&m.replace('\n', "; ")) })
    })?;
    let table: toml::Table = toml::from_str(text).map_err(|e| syntax(e.span().map(|s| s.start), show(e.message().trim())))?;
    Ok((table, doc))
}

/// Deserialises `T` from a table, naming the key of any type or unknown-field error.
pub(super) fn typed<T: serde::de::DeserializeOwned>(table: toml::Table, doc: &Doc<'_>) -> Result<T, ScenarioError> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." { String::new() } else { path };
        // toml appends "in `key`" on a second line; the key is named already.
        let inner = e.into_inner().to_string().lines().next().unwrap_or_default().trim().to_string();
        // For an unknown field, name the field itself.
        let key = match inner.strip_prefix("unknown field `").and_then(|r| r.split('`').next()) {
            Some(field) if key.is_empty() => field.to_string(),
            Some(field) if !key.ends_with(field) => format!("{key}.{field}"),
            _ => key,
        };
        doc.err(key, shorten_quoted(&inner))
    })
}
