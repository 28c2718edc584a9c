//! The MJPEG stream splitter, the Huffman-table splicing and the JPEG decoder on arbitrary bytes:
//! every frame is a picture of the size its header says, or an error; never a panic.
#![no_main]
use balltrack::frames::{DecodeOptions, FrameSource, MjpegFile};
use balltrack::vision::image::PixelFormat;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for format in [PixelFormat::YCbCr24, PixelFormat::Rgb24] {
        let opts = DecodeOptions {
            format,
            ..DecodeOptions::default()
        };
        let mut src = MjpegFile::from_bytes(data.to_vec(), opts);
        let mut n = 0;
        while let Some(item) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
            if let Ok(f) = item {
                assert_eq!(f.image.data.len(), format.row_bytes(f.image.width) * f.image.height);
            }
            n += 1;
            assert!(n <= data.len() / 4 + 1, "more frames than the bytes can hold");
        }
    }
    let _ = balltrack::frames::jpeg::with_huffman_tables(data);
});
