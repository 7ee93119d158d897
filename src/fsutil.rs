//! Small file-system helpers shared by every module that writes user files.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to a temporary file next to `path`, syncs it, then renames it over `path`.
/// A reader never sees a half-written file and a crash never destroys the previous version.
///
/// # Errors
/// Any I/O error of creating, writing or renaming the file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".to_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Encodes `image` in the format its file name's extension names (`.png`, `.jpg`, ...;
/// PNG when it names none) and writes it with [`write_atomically`]: a failed or interrupted
/// write leaves the previous file as it was.
///
/// # Errors
/// An encoding error (as `InvalidData`) or any I/O error of writing the file.
pub fn write_image_atomically<P, C>(
    path: &Path,
    image: &image::ImageBuffer<P, C>,
) -> std::io::Result<()>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let format = image::ImageFormat::from_path(path).unwrap_or(image::ImageFormat::Png);
    let mut bytes = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut bytes), format)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))?;
    write_atomically(path, &bytes)
}

/// A fresh, empty scratch folder under the system temp dir for a test named `name`.
#[cfg(test)]
pub(crate) fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("coilpick-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create test dir");
    dir
}

/// Pretty JSON for files people edit: like `serde_json::to_string_pretty`, but arrays that
/// hold no arrays or objects stay on one line (`[1296, 964]`, one matrix row per line).
///
/// # Errors
/// When `value` cannot be serialised.
pub fn pretty_json<T: serde::Serialize>(value: &T) -> serde_json::Result<String> {
    let text = serde_json::to_string_pretty(value)?;
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let mut in_string = false;
    while i < bytes.len() {
        let c = bytes[i];
        if in_string {
            out.push(char::from(c));
            if c == b'\\' && i + 1 < bytes.len() {
                out.push(char::from(bytes[i + 1]));
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
            i += 1;
            continue;
        }
        if c == b'"' {
            in_string = true;
        }
        if c == b'['
            && let Some(end) = flat_array_end(bytes, i)
        {
            let inner: Vec<&str> = text[i + 1..end].split(',').map(str::trim).collect();
            out.push('[');
            out.push_str(&inner.join(", "));
            out.push(']');
            i = end + 1;
            continue;
        }
        // Copy multi-byte UTF-8 sequences whole.
        let width = utf8_width(c);
        out.push_str(&text[i..i + width]);
        i += width;
    }
    Ok(out)
}

fn utf8_width(first: u8) -> usize {
    match first {
        0xF0..=0xFF => 4,
        0xE0..=0xEF => 3,
        0xC0..=0xDF => 2,
        _ => 1,
    }
}

/// If the array opening at `start` holds only numbers, booleans and nulls, the index of its `]`.
fn flat_array_end(bytes: &[u8], start: usize) -> Option<usize> {
    for (offset, &c) in bytes[start + 1..].iter().enumerate() {
        match c {
            b']' => return Some(start + 1 + offset),
            b'[' | b'{' | b'"' => return None,
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    #[test]
    fn pretty_json_keeps_flat_arrays_on_one_line() {
        let v = serde_json::json!({"size": [1, 2], "m": [[1.0, 0.0], [0.5, -2.0]], "s": ["a[", "b"], "e": []});
        let text = super::pretty_json(&v).unwrap();
        assert!(text.contains("\"size\": [1, 2]"), "{text}");
        assert!(text.contains("[1.0, 0.0],"), "{text}");
        assert!(text.contains("\"a[\""), "{text}");
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, v);
    }
}
