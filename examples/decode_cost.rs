//! What MJPEG decoding costs per frame on the board, by part: `decode_cost RECORDING [FRAMES]`.
//!
//! For each frame of an MJPEG recording (payloads read into memory first, outside the counted
//! regions) it brackets, with the qemu instruction counter's markers (`scripts/decode-cost.sh` runs
//! it under `qemu-arm -cpu cortex-a8`), three decodes of the same bytes, in this order:
//! `E` the entropy (Huffman) decoding alone ([`TurboDecoder::read_coefficients`] with `keep` false:
//! one lossless-transform pass with no output and no copy, which includes libjpeg-turbo's
//! allocation of its whole-frame coefficient arrays), `S` the 1/8 DCT-scaled decode
//! ([`TurboDecoder::decode_scaled`] at 8) and `F` the full decode (`decode_scaled` at 1: RGB straight
//! into the frame, no crop, no copy). One untimed round on the first frame grows the buffers first.
//! Prints one letter per bracket, in order, for matching the counter's log.

use balltrack::frames::coefs::Coefficients;
use balltrack::frames::recording::Recording;
use balltrack::frames::turbo::TurboDecoder;
use balltrack::icount as roi;
use balltrack::vision::image::{Image, PixelFormat};
use std::path::Path;

fn empty() -> Image {
    Image {
        width: 0,
        height: 0,
        format: PixelFormat::Rgb24,
        data: Vec::new(),
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next() else {
        eprintln!("usage: decode_cost RECORDING [FRAMES]");
        std::process::exit(2);
    };
    let limit = args
        .next()
        .map_or(usize::MAX, |n| n.parse().expect("FRAMES"));
    let mut rec = Recording::open(Path::new(&dir), PixelFormat::Rgb24).expect("a recording");
    let n = rec.entries().len().min(limit);
    let payloads: Vec<Vec<u8>> = (0..n).map(|i| rec.payload(i).expect("payload")).collect();
    let mut dec = TurboDecoder::new().expect("TurboJPEG");
    let (mut coefs, mut small, mut full) = (Coefficients::default(), empty(), empty());
    let mut kinds = String::new();
    if let Some(first) = payloads.first() {
        dec.read_coefficients(first, &mut coefs, false).unwrap();
        dec.decode_scaled(first, 8, &mut small).unwrap();
        dec.decode_scaled(first, 1, &mut full).unwrap();
    }
    for data in &payloads {
        roi::start();
        let e = dec.read_coefficients(data, &mut coefs, false);
        roi::stop();
        e.expect("entropy decode");
        kinds.push('E');
        roi::start();
        let s = dec.decode_scaled(data, 8, &mut small);
        roi::stop();
        s.expect("1/8 decode");
        kinds.push('S');
        roi::start();
        let f = dec.decode_scaled(data, 1, &mut full);
        roi::stop();
        f.expect("full decode");
        kinds.push('F');
        std::hint::black_box((&small.data[0], &full.data[0]));
    }
    println!("{kinds}");
    let (w, h) = (full.width, full.height);
    eprintln!("{w}x{h}: {n} frames, {} bytes median", {
        let mut l: Vec<usize> = payloads.iter().map(Vec::len).collect();
        l.sort_unstable();
        l.get(l.len() / 2).copied().unwrap_or(0)
    });
}
