//! What an upload is, from its bytes (never from its name).

/// The kinds of upload the server takes, and the file extension it stores each under (so that
/// `pmc_io::read_input` and ffmpeg read it as what its bytes are).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Mp4,
    Webm,
    Avi,
    Npy,
    Mat,
    Json,
    Csv,
}

impl Kind {
    pub fn extension(self) -> &'static str {
        match self {
            Kind::Mp4 => "mp4",
            Kind::Webm => "webm",
            Kind::Avi => "avi",
            Kind::Npy => "npy",
            Kind::Mat => "mat",
            Kind::Json => "json",
            Kind::Csv => "csv",
        }
    }

    pub fn is_video(self) -> bool {
        matches!(self, Kind::Mp4 | Kind::Webm | Kind::Avi)
    }
}

/// The kind of `bytes`, or why it is none the server takes.
pub fn sniff(bytes: &[u8]) -> Result<Kind, String> {
    if bytes.is_empty() {
        return Err("the upload is empty".into());
    }
    if bytes.len() >= 12 && &bytes[4..8] == b"ftyp" {
        return Ok(Kind::Mp4);
    }
    if bytes.starts_with(&[0x1A, 0x45, 0xDF, 0xA3]) {
        return Ok(Kind::Webm);
    }
    if bytes.len() >= 12 && &bytes[..4] == b"RIFF" && &bytes[8..12] == b"AVI " {
        return Ok(Kind::Avi);
    }
    if bytes.starts_with(b"\x93NUMPY") {
        return Ok(Kind::Npy);
    }
    if bytes.starts_with(b"MATLAB 5.0 MAT-file") {
        return Ok(Kind::Mat);
    }
    let head = &bytes[..bytes.len().min(4096)];
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        // A multi-byte character cut at the end of the head is still text.
        Err(e) if e.valid_up_to() + 4 >= head.len() && e.error_len().is_none() => std::str::from_utf8(&head[..e.valid_up_to()]).unwrap_or(""),
        Err(_) => return Err("not a video (MP4, MOV, WebM, AVI) or a keypoint file pmc reads (JSON, CSV, NPY, Penn Action .mat)".into()),
    };
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if t.starts_with('{') || t.starts_with('[') {
        return Ok(Kind::Json);
    }
    let first = t.lines().next().unwrap_or("");
    if first.contains(',') {
        return Ok(Kind::Csv);
    }
    Err("not a video (MP4, MOV, WebM, AVI) or a keypoint file pmc reads (JSON, CSV, NPY, Penn Action .mat)".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_from_bytes() {
        assert_eq!(sniff(b"\0\0\0\x20ftypisom\0\0\0\0"), Ok(Kind::Mp4));
        assert_eq!(sniff(&[0x1A, 0x45, 0xDF, 0xA3, 1, 2]), Ok(Kind::Webm));
        assert_eq!(sniff(b"\x93NUMPY\x01\x00"), Ok(Kind::Npy));
        assert_eq!(sniff(b"  {\"frames\": []}"), Ok(Kind::Json));
        assert_eq!(sniff(b"frame,joint,x,y\n0,nose,1,2\n"), Ok(Kind::Csv));
        assert!(sniff(b"").unwrap_err().contains("empty"));
        assert!(sniff(b"\x89PNG\r\n\x1a\n\0\0").is_err());
        assert!(sniff(b"hello world").is_err());
    }
}
