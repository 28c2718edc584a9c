//! Partial JPEG decoding with libjpeg-turbo (NEON on the Cortex-A8): only the region the tracker will
//! search is decoded, into its place in a full-size frame.
//!
//! The `turbojpeg` crate wraps whole-frame decoding but not TurboJPEG's cropping region, so this module
//! talks to `turbojpeg-sys` directly; all of the unsafe code of the project's decoding is here.

#[cfg(feature = "experimental")]
use super::coefs::Coefficients;
use super::jpeg::{ends_with_eoi, JpegError};
use super::restart::RestartIndex;
use crate::vision::image::{Image, PixelFormat, Rect};
use turbojpeg_sys as tj;

/// TurboJPEG's "no cropping region".
const UNCROPPED: tj::tjregion = tj::tjregion {
    x: 0,
    y: 0,
    w: 0,
    h: 0,
};

/// A TurboJPEG decompressor and its scratch buffer, reused from frame to frame.
pub struct TurboDecoder {
    handle: tj::tjhandle,
    /// A transform handle for lossless rewrites ([`TurboDecoder::with_restart_rows`]) and, with
    /// the `experimental` feature, reading coefficients; made on first use.
    transform: tj::tjhandle,
    scratch: Vec<u8>,
    /// The restart segments of the frame being decoded, when it has them.
    restarts: RestartIndex,
    /// The frame from a restart segment on ([`RestartIndex::slice`]), what a decode below the top
    /// of a frame with restart markers reads instead of the frame.
    slice: Vec<u8>,
    /// How many decodes entered a frame at a restart segment (for tests and measurements).
    entered: u64,
}

// SAFETY: a TurboJPEG handle is not tied to the thread that created it; it is only used through
// `&mut self`, never from two threads at once.
unsafe impl Send for TurboDecoder {}

impl Drop for TurboDecoder {
    fn drop(&mut self) {
        // SAFETY: the handles came from tj3Init and are destroyed once (tj3Destroy ignores null).
        unsafe {
            tj::tj3Destroy(self.handle);
            if !self.transform.is_null() {
                tj::tj3Destroy(self.transform);
            }
        }
    }
}

impl TurboDecoder {
    /// A decompressor.
    ///
    /// # Errors
    /// When TurboJPEG cannot be initialised (out of memory).
    pub fn new() -> Result<Self, JpegError> {
        // SAFETY: plain constructor call; a null result is handled.
        let handle = unsafe { tj::tj3Init(tj::TJINIT_TJINIT_DECOMPRESS as i32) };
        if handle.is_null() {
            return Err(JpegError::Corrupt("cannot initialise TurboJPEG".into()));
        }
        Ok(TurboDecoder {
            handle,
            transform: std::ptr::null_mut(),
            scratch: Vec::new(),
            restarts: RestartIndex::default(),
            slice: Vec::new(),
            entered: 0,
        })
    }

    fn error(&self) -> JpegError {
        error_of(self.handle)
    }

    /// Entropy-decodes the whole frame once into `out` (its quantised DCT coefficients, every
    /// component), by TurboJPEG's lossless transform with no operation and no output: its
    /// `customFilter` is handed each row of blocks, which is copied into `out`'s reused stores.
    /// With `keep` false the rows are not even copied (to measure the entropy decoding alone).
    /// Restart markers, when the stream has them, are handled by the decoder as in any decode.
    ///
    /// # Errors
    /// [`JpegError`] for empty, truncated or corrupt data, or a layout [`Coefficients`] does not
    /// support (more than 3 components, sampling factors other than 1 and 2, 12-bit).
    #[cfg(feature = "experimental")]
    pub fn read_coefficients(
        &mut self,
        data: &[u8],
        out: &mut Coefficients,
        keep: bool,
    ) -> Result<(usize, usize), JpegError> {
        let (w, h, _) = self.header(data)?;
        out.parse_header(data)?;
        if (out.width, out.height) != (w, h) {
            return Err(JpegError::Corrupt(format!(
                "SOF says {}x{}, the decoder {w}x{h}",
                out.width, out.height
            )));
        }
        let handle = self.transformer()?;
        let xform = tj::tjtransform {
            r: UNCROPPED,
            op: tj::TJXOP_TJXOP_NONE as i32,
            options: (tj::TJXOPT_NOOUTPUT | tj::TJXOPT_COPYNONE) as i32,
            data: (out as *mut Coefficients).cast(),
            customFilter: Some(if keep { store_rows } else { skip_rows }),
        };
        let mut dst: *mut u8 = std::ptr::null_mut();
        let mut dst_size: tj::size_t = 0;
        // SAFETY: data outlives the call; with TJXOPT_NOOUTPUT nothing is written to dst (the
        // pointers must only be non-null); `xform.data` points at `out`, which the callback alone
        // uses while the call runs, and `out` is not touched otherwise until it returns.
        let rc = unsafe { transform_one(handle, data, (&mut dst, &mut dst_size), &xform) };
        if rc != 0 {
            return Err(error_of(handle));
        }
        Ok((w, h))
    }

    /// The transform handle, made on first use.
    fn transformer(&mut self) -> Result<tj::tjhandle, JpegError> {
        if self.transform.is_null() {
            // SAFETY: plain constructor call; a null result is handled.
            self.transform = unsafe { tj::tj3Init(tj::TJINIT_TJINIT_TRANSFORM as i32) };
            if self.transform.is_null() {
                return Err(JpegError::Corrupt("cannot initialise TurboJPEG".into()));
            }
        }
        Ok(self.transform)
    }

    /// The frame rewritten losslessly (the same coefficients, so the same pixels) with a restart
    /// marker every `rows` rows of MCUs (0: none), to make recordings that stand for a camera
    /// stream with restart markers. The Huffman tables become the standard ones.
    ///
    /// # Errors
    /// [`JpegError`] for empty, truncated or corrupt data, or `rows` over 65535.
    pub fn with_restart_rows(&mut self, data: &[u8], rows: usize) -> Result<Vec<u8>, JpegError> {
        self.header(data)?;
        let rows = i32::try_from(rows)
            .ok()
            .filter(|&r| r <= 65535)
            .ok_or_else(|| JpegError::Corrupt(format!("restart interval {rows} rows")))?;
        let handle = self.transformer()?;
        let xform = tj::tjtransform {
            r: UNCROPPED,
            op: tj::TJXOP_TJXOP_NONE as i32,
            options: 0,
            data: std::ptr::null_mut(),
            customFilter: None,
        };
        let mut dst: *mut u8 = std::ptr::null_mut();
        let mut dst_size: tj::size_t = 0;
        // SAFETY: data outlives the calls; TurboJPEG allocates `dst`, which is copied and then
        // freed with tj3Free exactly once.
        unsafe {
            if tj::tj3Set(handle, tj::TJPARAM_TJPARAM_RESTARTROWS as i32, rows) != 0 {
                return Err(error_of(handle));
            }
            let rc = transform_one(handle, data, (&mut dst, &mut dst_size), &xform);
            let out = (rc == 0 && !dst.is_null())
                .then(|| std::slice::from_raw_parts(dst, dst_size as usize).to_vec());
            tj::tj3Free(dst.cast());
            let out = out.ok_or_else(|| error_of(handle));
            // The handle is reused (and reads coefficients): back to no restart markers.
            tj::tj3Set(handle, tj::TJPARAM_TJPARAM_RESTARTROWS as i32, 0);
            out
        }
    }

    /// Checks the frame's framing and parses its header: width, height and subsampling.
    fn header(&mut self, data: &[u8]) -> Result<(usize, usize, i32), JpegError> {
        if data.is_empty() {
            return Err(JpegError::Empty);
        }
        if data.len() < 4 || data[0] != 0xFF || data[1] != 0xD8 {
            return Err(JpegError::NotJpeg);
        }
        if !ends_with_eoi(data) {
            return Err(JpegError::Truncated(
                "no end-of-image marker: the frame was cut off",
            ));
        }
        // SAFETY: data is a valid slice for the duration of the call.
        if unsafe { tj::tj3DecompressHeader(self.handle, data.as_ptr(), data.len() as _) } != 0 {
            return Err(self.error());
        }
        // SAFETY: reading parameters of a handle whose header was just parsed.
        let (w, h, subsamp) = unsafe {
            (
                tj::tj3Get(self.handle, tj::TJPARAM_TJPARAM_JPEGWIDTH as i32),
                tj::tj3Get(self.handle, tj::TJPARAM_TJPARAM_JPEGHEIGHT as i32),
                tj::tj3Get(self.handle, tj::TJPARAM_TJPARAM_SUBSAMP as i32),
            )
        };
        if w <= 0 || h <= 0 {
            return Err(JpegError::Corrupt(format!("bad size {w}x{h}")));
        }
        Ok((w as usize, h as usize, subsamp))
    }

    /// The frame's size (width, height) from its header, without decoding it.
    ///
    /// # Errors
    /// [`JpegError`] for empty, truncated or corrupt data.
    pub fn size(&mut self, data: &[u8]) -> Result<(usize, usize), JpegError> {
        self.header(data).map(|(w, h, _)| (w, h))
    }

    /// How many decodes so far started at a restart segment below the top of their frame.
    pub fn restart_entries(&self) -> u64 {
        self.entered
    }

    /// Prepares a decode of `data`'s full-resolution rows `y..y_end` at 1/`scale`: when the frame
    /// has a restart segment beginning a row of MCUs above `y` (not at its top), the frame from
    /// there on is written to `self.slice`, the handle parses its header, and the segment's first
    /// pixel row is returned; otherwise 0 (decode `data` itself, whose header the handle holds).
    /// The rows above the cut are then never entropy-decoded.
    fn enter_below(
        &mut self,
        data: &[u8],
        (y, y_end): (usize, usize),
        scale: usize,
    ) -> Result<usize, JpegError> {
        let Some((k, y_start)) = self.restarts.cut(data, y, scale) else {
            return Ok(0);
        };
        self.restarts
            .slice(data, k, y_start, y_end, &mut self.slice);
        // SAFETY: the slice is a valid buffer for the duration of the call.
        let rc = unsafe {
            tj::tj3DecompressHeader(self.handle, self.slice.as_ptr(), self.slice.len() as _)
        };
        if rc != 0 {
            return Err(self.error());
        }
        self.entered += 1;
        Ok(y_start)
    }

    /// Decodes the whole JPEG at 1/`scale` of its size (`scale` 1, 2, 4 or 8) as RGB into `out`,
    /// which becomes `ceil(w / scale)` x `ceil(h / scale)`. libjpeg-turbo's scaled inverse DCT
    /// computes only the low frequencies of each block (at 1/8 only its mean), so each output pixel
    /// is about the mean of its `scale` x `scale` block; the entropy decoding is the same as for the
    /// whole frame. Returns the full-resolution size.
    ///
    /// # Errors
    /// [`JpegError`] for empty, truncated or corrupt data, or a scale TurboJPEG lacks.
    pub fn decode_scaled(
        &mut self,
        data: &[u8],
        scale: usize,
        out: &mut Image,
    ) -> Result<(usize, usize), JpegError> {
        self.decode_scaled_rows(data, scale, None, out)
            .map(|(w, h, _)| (w, h))
    }

    /// [`TurboDecoder::decode_scaled`] of only the rows `rows` (full-resolution rows: first, one
    /// past the last; `None`: all of them) into their place in `out`, which is sized as for the whole
    /// frame; its other rows keep whatever they held. TurboJPEG's cropping region at the scale: the
    /// rows above are entropy-decoded but not inverse-transformed (unless the frame has restart
    /// markers: then decoding starts at the last restart segment that begins a row of MCUs above
    /// the band, [`RestartIndex`], and the rows above that are never read), and decoding stops
    /// after the last row, so the rows below are never read. Returns the full-resolution size and the
    /// full-resolution rows the decoded rows of `out` cover (the band widened to whole rows of `out`).
    ///
    /// # Errors
    /// [`JpegError`] for empty, truncated or corrupt data, or a scale TurboJPEG lacks.
    pub fn decode_scaled_rows(
        &mut self,
        data: &[u8],
        scale: usize,
        rows: Option<(usize, usize)>,
        out: &mut Image,
    ) -> Result<(usize, usize, (usize, usize)), JpegError> {
        if ![1, 2, 4, 8].contains(&scale) {
            return Err(JpegError::Corrupt(format!("unsupported scale 1/{scale}")));
        }
        let (w, h, _) = self.header(data)?;
        let (sw, sh) = (w.div_ceil(scale), h.div_ceil(scale));
        // No rows of this frame (a hint for frames of another size): all of them.
        let (y0, y1) = rows.filter(|&(a, b)| a < b.min(h)).unwrap_or((0, h));
        let (sy0, sy1) = (y0 / scale, y1.min(h).div_ceil(scale));
        // Rows of MCUs start at multiples of 8 rows, so the cut is a whole scaled row.
        let y_start = self.enter_below(data, (sy0 * scale, sy1 * scale), scale)?;
        let cut = y_start / scale;
        let crop = if (sy0, sy1) == (cut, sh) {
            UNCROPPED
        } else {
            tj::tjregion {
                x: 0,
                y: (sy0 - cut) as i32,
                w: 0,
                h: (sy1 - sy0) as i32,
            }
        };
        self.set_scale_and_crop(scale, crop)?;
        if out.width != sw || out.height != sh || out.format != PixelFormat::Rgb24 {
            out.width = sw;
            out.height = sh;
            out.format = PixelFormat::Rgb24;
            out.data.resize(sw * sh * 3, 0);
        }
        let pitch = sw * 3;
        let Some(dst) = out.data.get_mut(sy0 * pitch..sy1 * pitch) else {
            return Err(JpegError::Corrupt("output buffer too small".into()));
        };
        let src: &[u8] = if y_start > 0 { &self.slice } else { data };
        // SAFETY: `dst` holds sy1 - sy0 rows of sw * 3 bytes, exactly the rows the cropping region
        // (full scaled width, rows sy0..sy1 of TJSCALED of the header's size, less the `cut` rows
        // of a slice, whose height is the frame's less `y_start`, a multiple of `scale`) makes
        // TurboJPEG write, at the pitch given; `src` (whose header the handle parsed) outlives the call.
        let rc = unsafe {
            tj::tj3Decompress8(
                self.handle,
                src.as_ptr(),
                src.len() as _,
                dst.as_mut_ptr(),
                pitch as i32,
                tj::TJPF_TJPF_RGB,
            )
        };
        if rc != 0 {
            return Err(self.error());
        }
        Ok((w, h, (sy0 * scale, (sy1 * scale).min(h))))
    }

    /// Sets the scaling factor 1/`scale`, then the cropping region (in scaled pixels), on the
    /// handle whose header was just parsed.
    fn set_scale_and_crop(&mut self, scale: usize, crop: tj::tjregion) -> Result<(), JpegError> {
        let factor = tj::tjscalingfactor {
            num: 1,
            denom: scale as i32,
        };
        // SAFETY: plain parameter calls on a live handle whose header was just parsed; the cropping
        // region is cleared first, as a scaling factor may not change under one, and set after the
        // factor it is measured in.
        let ok = unsafe {
            tj::tj3SetCroppingRegion(self.handle, UNCROPPED) == 0
                && tj::tj3SetScalingFactor(self.handle, factor) == 0
                && tj::tj3SetCroppingRegion(self.handle, crop) == 0
        };
        if ok {
            Ok(())
        } else {
            Err(self.error())
        }
    }

    /// [`TurboDecoder::decode_region`] of the rows `y0..y1` (clamped to the frame), whole rows.
    ///
    /// # Errors
    /// As [`TurboDecoder::decode_region`].
    pub fn decode_rows(
        &mut self,
        data: &[u8],
        (y0, y1): (usize, usize),
        out: &mut Image,
    ) -> Result<Rect, JpegError> {
        // Any width: the crop is clamped to the frame's.
        let rows = Rect {
            x: 0,
            y: y0,
            w: usize::MAX,
            h: y1.saturating_sub(y0),
        };
        self.decode_region(data, Some(rows), out)
    }

    /// Decodes `region` of the JPEG (all of it when `None`) as RGB into `out`, which is resized to the
    /// whole frame; pixels outside the decoded rectangle keep whatever they held. The region is widened
    /// to whole MCUs, as the decoder requires. A frame with restart markers is entered at the last
    /// restart segment that begins a row of MCUs at or above the region, as for
    /// [`TurboDecoder::decode_scaled_rows`]. Returns the rectangle that was decoded.
    ///
    /// # Errors
    /// [`JpegError`] for empty, truncated or corrupt data. Never panics.
    pub fn decode_region(
        &mut self,
        data: &[u8],
        region: Option<Rect>,
        out: &mut Image,
    ) -> Result<Rect, JpegError> {
        let (w, h, subsamp) = self.header(data)?;
        let full = Rect::full(w, h);
        let crop = region_crop(w, h, subsamp, region);
        let y_start = self.enter_below(data, (crop.y, crop.y + crop.h), 1)?;
        let tjr = if crop == full {
            UNCROPPED
        } else {
            tj::tjregion {
                x: crop.x as i32,
                y: (crop.y - y_start) as i32,
                w: crop.w as i32,
                h: crop.h as i32,
            }
        };
        self.set_scale_and_crop(1, tjr)?;
        if out.width != w || out.height != h || out.format != PixelFormat::Rgb24 {
            *out = Image {
                width: w,
                height: h,
                format: PixelFormat::Rgb24,
                data: vec![0; w * h * 3],
            };
        }
        self.scratch.resize(crop.w * crop.h * 3, 0);
        let src: &[u8] = if y_start > 0 { &self.slice } else { data };
        // SAFETY: scratch holds crop.h rows of crop.w * 3 bytes, the pitch given (the region lies
        // in the slice, which holds every row from `y_start` down); `src` outlives the call.
        let rc = unsafe {
            tj::tj3Decompress8(
                self.handle,
                src.as_ptr(),
                src.len() as _,
                self.scratch.as_mut_ptr(),
                (crop.w * 3) as i32,
                tj::TJPF_TJPF_RGB,
            )
        };
        if rc != 0 {
            return Err(self.error());
        }
        for j in 0..crop.h {
            let src = &self.scratch[j * crop.w * 3..(j + 1) * crop.w * 3];
            let o = ((crop.y + j) * w + crop.x) * 3;
            out.data[o..o + crop.w * 3].copy_from_slice(src);
        }
        Ok(crop)
    }
}

/// The part of a `w` x `h` frame with subsampling `subsamp` that decoding `region` decodes:
/// `region` clipped to the frame and widened left to whole MCUs, as the decoder requires (the whole
/// frame for no region or one outside it).
fn region_crop(w: usize, h: usize, subsamp: i32, region: Option<Rect>) -> Rect {
    let mcu_w = match subsamp as tj::TJSAMP {
        tj::TJSAMP_TJSAMP_422 | tj::TJSAMP_TJSAMP_420 => 16,
        tj::TJSAMP_TJSAMP_411 | tj::TJSAMP_TJSAMP_441 => 32,
        _ => 8,
    };
    match region {
        Some(r) if r.x < w && r.y < h && r.w > 0 && r.h > 0 => {
            let x0 = r.x / mcu_w * mcu_w;
            let x1 = (r.x + r.w).min(w);
            let y1 = (r.y + r.h).min(h);
            Rect {
                x: x0,
                y: r.y,
                w: x1 - x0,
                h: y1 - r.y,
            }
        }
        _ => Rect::full(w, h),
    }
}

/// `tj3Transform` of `data` by the one transform `xform` into `dst` (a buffer and its size, that
/// TurboJPEG allocates unless the transform writes nothing); its return code.
///
/// # Safety
/// `handle` is a live transform handle, and `xform.data` points at what `xform`'s custom filter
/// expects for the duration of the call.
unsafe fn transform_one(
    handle: tj::tjhandle,
    data: &[u8],
    (dst, dst_size): (&mut *mut u8, &mut tj::size_t),
    xform: &tj::tjtransform,
) -> i32 {
    // SAFETY: `data` is a live slice of its length; the rest is the caller's promise.
    unsafe {
        tj::tj3Transform(
            handle,
            data.as_ptr(),
            data.len() as _,
            1,
            dst,
            dst_size,
            xform,
        )
    }
}

/// The transform's filter: copies one row of blocks into the [`Coefficients`] in `data`.
#[cfg(feature = "experimental")]
unsafe extern "C" fn store_rows(
    coeffs: *mut std::os::raw::c_short,
    array: tj::tjregion,
    _plane: tj::tjregion,
    component: std::os::raw::c_int,
    _transform_id: std::os::raw::c_int,
    transform: *mut tj::tjtransform,
) -> std::os::raw::c_int {
    if coeffs.is_null() || transform.is_null() || array.w <= 0 || array.h != 8 || array.y < 0 {
        return -1;
    }
    // SAFETY: libjpeg passes the transform given to tj3Transform, whose `data` is the
    // `&mut Coefficients` of `read_coefficients`, alive and not otherwise used during the call;
    // `coeffs` points at `array.w / 8` blocks of 64 coefficients (one JBLOCKROW).
    unsafe {
        let out = &mut *(*transform).data.cast::<Coefficients>();
        let n = array.w as usize / 8 * 64;
        let row = std::slice::from_raw_parts(coeffs as *const i16, n);
        if out.store_row(component as usize, array.y as usize / 8, row) {
            0
        } else {
            -1
        }
    }
}

/// A filter that keeps nothing (the entropy decoding alone, for measurements).
#[cfg(feature = "experimental")]
unsafe extern "C" fn skip_rows(
    _coeffs: *mut std::os::raw::c_short,
    _array: tj::tjregion,
    _plane: tj::tjregion,
    _component: std::os::raw::c_int,
    _transform_id: std::os::raw::c_int,
    _transform: *mut tj::tjtransform,
) -> std::os::raw::c_int {
    0
}

fn error_of(handle: tj::tjhandle) -> JpegError {
    // SAFETY: tj3GetErrorStr returns a NUL-terminated static or per-handle string.
    let msg = unsafe { std::ffi::CStr::from_ptr(tj::tj3GetErrorStr(handle)) };
    JpegError::Corrupt(msg.to_string_lossy().into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/sunny_sample/frame_0005.jpg"
        ))
        .unwrap()
    }

    #[test]
    fn a_region_decodes_like_the_whole_frame_there() {
        let data = sample();
        let mut d = TurboDecoder::new().unwrap();
        let mut whole = Image {
            width: 0,
            height: 0,
            format: PixelFormat::Rgb24,
            data: vec![],
        };
        assert_eq!(
            d.decode_region(&data, None, &mut whole).unwrap(),
            Rect::full(720, 480)
        );
        let mut part = whole.clone();
        part.data.iter_mut().for_each(|v| *v = 0);
        let r = d
            .decode_region(
                &data,
                Some(Rect {
                    x: 300,
                    y: 100,
                    w: 90,
                    h: 70,
                }),
                &mut part,
            )
            .unwrap();
        assert!(
            r.x <= 300 && r.x.is_multiple_of(16) && r.x + r.w >= 390 && r.y == 100 && r.h == 70,
            "{r:?}"
        );
        let mut worst = 0;
        for y in r.y + 2..r.y + r.h - 2 {
            for x in r.x + 2..r.x + r.w - 2 {
                for k in 0..3 {
                    worst = worst.max((whole.rgb(x, y)[k] as i32 - part.rgb(x, y)[k] as i32).abs());
                }
            }
        }
        assert!(
            worst <= 2,
            "region differs from the whole decode by {worst}"
        );
        assert_eq!(
            part.rgb(10, 10),
            [0, 0, 0],
            "outside the region is untouched"
        );
        // And agrees with the pure-Rust decoder to within rounding.
        let z = super::super::jpeg::decode(&data, PixelFormat::Rgb24).unwrap();
        let diff = (0..720)
            .map(|x| (z.rgb(x, 200)[0] as i32 - whole.rgb(x, 200)[0] as i32).abs())
            .max()
            .unwrap();
        assert!(diff <= 4, "{diff}");
    }

    #[test]
    fn a_scaled_decode_is_the_block_means_and_leaves_no_scale_behind() {
        let data = sample();
        let mut d = TurboDecoder::new().unwrap();
        let mut whole = Image {
            width: 0,
            height: 0,
            format: PixelFormat::Rgb24,
            data: vec![],
        };
        d.decode_region(&data, None, &mut whole).unwrap();
        let mut copy = whole.clone();
        for k in [2usize, 4, 8] {
            assert_eq!(d.decode_scaled(&data, k, &mut copy).unwrap(), (720, 480));
            assert_eq!(
                (copy.width, copy.height),
                (720usize.div_ceil(k), 480usize.div_ceil(k))
            );
            // Each pixel is about the mean of its k x k block (the scaled IDCT keeps the low
            // frequencies): compared over the frame, the mean difference is small.
            let (mut sum, mut n) = (0i64, 0i64);
            for y in 0..copy.height {
                for x in 0..copy.width {
                    let mut mean = [0i64; 3];
                    for j in 0..k {
                        for i in 0..k {
                            let p = whole.rgb(x * k + i, y * k + j);
                            (0..3).for_each(|c| mean[c] += p[c] as i64);
                        }
                    }
                    let c = copy.rgb(x, y);
                    for ch in 0..3 {
                        sum += (mean[ch] / (k * k) as i64 - c[ch] as i64).abs();
                        n += 1;
                    }
                }
            }
            assert!(sum / n <= 3, "1/{k}: mean difference {}", sum / n);
        }
        assert!(d.decode_scaled(&data, 3, &mut copy).is_err());
        // A region decoded after a scaled decode is at full resolution again.
        let mut again = whole.clone();
        let r = Rect {
            x: 320,
            y: 200,
            w: 64,
            h: 40,
        };
        again.data.iter_mut().for_each(|v| *v = 0);
        let got = d.decode_region(&data, Some(r), &mut again).unwrap();
        assert_eq!((again.width, again.height), (720, 480));
        let mut worst = 0;
        for y in got.y + 2..got.y + got.h - 2 {
            for x in got.x + 2..got.x + got.w - 2 {
                for c in 0..3 {
                    worst =
                        worst.max((whole.rgb(x, y)[c] as i32 - again.rgb(x, y)[c] as i32).abs());
                }
            }
        }
        assert!(
            worst <= 2,
            "the region differs from the whole decode by {worst}"
        );
    }

    #[test]
    fn bad_data_is_an_error() {
        let mut d = TurboDecoder::new().unwrap();
        let mut img = Image {
            width: 0,
            height: 0,
            format: PixelFormat::Rgb24,
            data: vec![],
        };
        assert!(d.decode_region(&[], None, &mut img).is_err());
        assert!(d
            .decode_region(b"not a jpeg at all", None, &mut img)
            .is_err());
        let data = sample();
        assert!(d
            .decode_region(&data[..data.len() / 2], None, &mut img)
            .is_err());
        let mut garbage = data.clone();
        for b in garbage.iter_mut().skip(700).step_by(5).take(2000) {
            *b = 0x33;
        }
        let _ = d.decode_region(&garbage, None, &mut img); // an error or a damaged picture, never a crash
    }
}

#[cfg(test)]
mod coefficient_tests {
    use super::*;

    fn rgb(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            format: PixelFormat::Rgb24,
            data: vec![0; width * height * 3],
        }
    }

    /// The sample frame encoded again by libjpeg-turbo with the given subsampling and restart
    /// interval (rows of MCUs; 0: no DRI marker).
    // The TJSAMP enum's integer type differs between targets; the casts are for the other one.
    fn encode(subsamp: tj::TJSAMP, restart_rows: i32) -> Vec<u8> {
        encode_with(subsamp, tj::TJPARAM_TJPARAM_RESTARTROWS, restart_rows)
    }

    /// [`encode`] with the restart interval set by `param` (TJPARAM_RESTARTROWS or
    /// TJPARAM_RESTARTBLOCKS, in MCUs) to `value`.
    #[allow(clippy::unnecessary_cast)]
    fn encode_with(subsamp: tj::TJSAMP, param: tj::TJPARAM, value: i32) -> Vec<u8> {
        let data = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/sunny_sample/frame_0005.jpg"
        ))
        .unwrap();
        let mut d = TurboDecoder::new().unwrap();
        let mut img = rgb(0, 0);
        d.decode_region(&data, None, &mut img).unwrap();
        // SAFETY: test-only encoder calls on a fresh handle; the output buffer is freed with tj3Free.
        unsafe {
            let h = tj::tj3Init(tj::TJINIT_TJINIT_COMPRESS as i32);
            assert!(!h.is_null());
            assert_eq!(
                tj::tj3Set(h, tj::TJPARAM_TJPARAM_SUBSAMP as i32, subsamp as i32),
                0
            );
            assert_eq!(tj::tj3Set(h, tj::TJPARAM_TJPARAM_QUALITY as i32, 90), 0);
            assert_eq!(tj::tj3Set(h, param as i32, value), 0);
            let mut buf: *mut u8 = std::ptr::null_mut();
            let mut size: usize = 0;
            let rc = tj::tj3Compress8(
                h,
                img.data.as_ptr(),
                img.width as i32,
                (img.width * 3) as i32,
                img.height as i32,
                tj::TJPF_TJPF_RGB,
                &mut buf,
                &mut size as *mut usize as _,
            );
            assert_eq!(rc, 0);
            let out = std::slice::from_raw_parts(buf, size).to_vec();
            tj::tj3Free(buf.cast());
            tj::tj3Destroy(h);
            out
        }
    }

    fn has_dri(jpeg: &[u8]) -> bool {
        jpeg.windows(2).any(|w| w == [0xFF, 0xDD])
    }

    /// Mean and largest absolute difference over every byte of two same-size images.
    fn diff(a: &Image, b: &Image) -> (f64, i32) {
        let mut sum = 0i64;
        let mut worst = 0;
        for (x, y) in a.data.iter().zip(&b.data) {
            let d = (*x as i32 - *y as i32).abs();
            sum += d as i64;
            worst = worst.max(d);
        }
        (sum as f64 / a.data.len() as f64, worst)
    }

    /// Our inverse DCT of the coefficients against libjpeg-turbo's own full decode of the same
    /// JPEG, for 4:4:4, 4:2:2 (the C920's MJPEG) and 4:2:0, with and without restart markers.
    /// Tolerance: mean absolute difference 0.5 levels, none over 8 (libjpeg's integer IDCT and
    /// its upsampling round differently; edges of saturated colour differ most).
    #[cfg(feature = "experimental")]
    #[test]
    fn coefficient_idct_matches_libjpeg_full_decode_with_and_without_restarts() {
        let mut d = TurboDecoder::new().unwrap();
        for subsamp in [
            tj::TJSAMP_TJSAMP_444,
            tj::TJSAMP_TJSAMP_422,
            tj::TJSAMP_TJSAMP_420,
        ] {
            let mut first: Option<Vec<i16>> = None;
            for restart in [0, 1] {
                let jpeg = encode(subsamp, restart);
                assert_eq!(has_dri(&jpeg), restart > 0);
                let mut want = rgb(0, 0);
                d.decode_region(&jpeg, None, &mut want).unwrap();
                let mut c = Coefficients::default();
                assert_eq!(
                    d.read_coefficients(&jpeg, &mut c, true).unwrap(),
                    (720, 480)
                );
                let mut got = rgb(720, 480);
                c.region_into(Rect::full(720, 480), &mut got).unwrap();
                let (mean, worst) = diff(&want, &got);
                assert!(
                    mean <= 0.5 && worst <= 8,
                    "subsampling {subsamp}, restart {restart}: mean {mean:.3}, worst {worst}"
                );
                // The same picture with and without restart markers: the same coefficients.
                let all: Vec<i16> = c.comps.iter().flat_map(|k| k.coefs.clone()).collect();
                match &first {
                    None => first = Some(all),
                    Some(f) => assert!(f == &all, "restart markers changed the coefficients"),
                }
            }
        }
    }

    #[cfg(feature = "experimental")]
    #[test]
    fn a_region_is_exactly_the_whole_inverse_there_and_nothing_else() {
        let jpeg = encode(tj::TJSAMP_TJSAMP_422, 0);
        let mut d = TurboDecoder::new().unwrap();
        let mut c = Coefficients::default();
        d.read_coefficients(&jpeg, &mut c, true).unwrap();
        let mut whole = rgb(720, 480);
        c.region_into(Rect::full(720, 480), &mut whole).unwrap();
        let mut part = rgb(720, 480);
        part.data.fill(7);
        let r = Rect {
            x: 301,
            y: 99,
            w: 91,
            h: 71,
        };
        c.region_into(r, &mut part).unwrap();
        for y in 0..480 {
            for x in 0..720 {
                let inside = x >= r.x && x < r.x + r.w && y >= r.y && y < r.y + r.h;
                let want = if inside { whole.rgb(x, y) } else { [7, 7, 7] };
                assert_eq!(part.rgb(x, y), want, "({x}, {y})");
            }
        }
    }

    #[cfg(feature = "experimental")]
    #[test]
    fn block_mean_copies_match_libjpeg_scaled_decodes() {
        let mut d = TurboDecoder::new().unwrap();
        for restart in [0, 2] {
            let jpeg = encode(tj::TJSAMP_TJSAMP_422, restart);
            let mut c = Coefficients::default();
            d.read_coefficients(&jpeg, &mut c, true).unwrap();
            for k in [2usize, 4, 8] {
                let mut want = rgb(0, 0);
                d.decode_scaled(&jpeg, k, &mut want).unwrap();
                let mut got = rgb(0, 0);
                c.copy_into(k, PixelFormat::Rgb24, &mut got).unwrap();
                assert_eq!((got.width, got.height), (want.width, want.height));
                let (mean, _) = diff(&want, &got);
                assert!(mean <= 2.0, "1/{k}, restart {restart}: mean {mean:.3}");
            }
            assert!(c.copy_into(3, PixelFormat::Rgb24, &mut rgb(0, 0)).is_err());
        }
    }

    /// A band of rows decoded at a scale is the whole scaled decode in those rows (within one
    /// level), for 4:2:0 and 4:2:2 (the C920's MJPEG), with and without restart markers, bands
    /// starting on and off the rows of MCUs; the other rows of the output are left alone.
    #[test]
    fn a_band_at_a_scale_is_the_whole_scaled_decode_in_its_rows() {
        let mut d = TurboDecoder::new().unwrap();
        for subsamp in [tj::TJSAMP_TJSAMP_420, tj::TJSAMP_TJSAMP_422] {
            for restart in [0, 1] {
                let jpeg = encode(subsamp, restart);
                assert_eq!(has_dri(&jpeg), restart > 0);
                for k in [2usize, 4, 8] {
                    let mut whole = rgb(0, 0);
                    d.decode_scaled(&jpeg, k, &mut whole).unwrap();
                    for (y0, y1) in [(0, 100), (96, 250), (133, 301), (300, 480), (470, 480)] {
                        let mut band = rgb(whole.width, whole.height);
                        band.data.fill(7);
                        let (w, h, (r0, r1)) = d
                            .decode_scaled_rows(&jpeg, k, Some((y0, y1)), &mut band)
                            .unwrap();
                        assert_eq!((w, h), (720, 480));
                        assert!(r0 <= y0 && r1 >= y1 && r0 % k == 0, "{r0}..{r1}");
                        let rows = r0 / k..r1.div_ceil(k);
                        let mut worst = 0;
                        for y in 0..whole.height {
                            for x in 0..whole.width {
                                let (a, b) = (whole.rgb(x, y), band.rgb(x, y));
                                if !rows.contains(&y) {
                                    assert_eq!(b, [7, 7, 7], "({x}, {y}) outside {rows:?}");
                                    continue;
                                }
                                for c in 0..3 {
                                    worst = worst.max((a[c] as i32 - b[c] as i32).abs());
                                }
                            }
                        }
                        assert!(
                            worst <= 1,
                            "{subsamp} restart {restart} 1/{k} rows {y0}..{y1}: worst {worst}"
                        );
                    }
                }
            }
        }
        // Rows that are not in the frame: the whole frame.
        let jpeg = encode(tj::TJSAMP_TJSAMP_420, 0);
        for rows in [(10, 10), (500, 600)] {
            let got = d.decode_scaled_rows(&jpeg, 2, Some(rows), &mut rgb(0, 0));
            assert_eq!(got.unwrap(), (720, 480, (0, 480)));
        }
    }

    /// Rows below a band are never read: a frame whose entropy-coded data is cut off below the
    /// band (an end-of-image marker where the rest of the rows were) decodes the band cleanly,
    /// while the whole frame is an error.
    #[test]
    fn a_band_never_reads_the_rows_below_it() {
        let mut d = TurboDecoder::new().unwrap();
        let jpeg = encode(tj::TJSAMP_TJSAMP_422, 0);
        let mut cut = jpeg[..jpeg.len() * 3 / 5].to_vec();
        cut.extend_from_slice(&[0xFF, 0xD9]);
        let mut img = rgb(0, 0);
        assert!(d.decode_scaled(&cut, 2, &mut img).is_err());
        d.decode_scaled_rows(&cut, 2, Some((100, 160)), &mut img)
            .unwrap();
        let mut whole = rgb(0, 0);
        d.decode_scaled(&jpeg, 2, &mut whole).unwrap();
        for x in 0..whole.width {
            for y in 50..80 {
                let (a, b) = (whole.rgb(x, y), img.rgb(x, y));
                assert!(
                    (0..3).all(|c| (a[c] as i32 - b[c] as i32).abs() <= 1),
                    "({x}, {y})"
                );
            }
        }
    }

    /// Bands (at scales 1, 2, 4, 8) and full-resolution regions of the frame starting at many rows,
    /// decoded from frames with restart markers every 1 or 2 rows of MCUs (or every 7 MCUs, which
    /// begins a row of MCUs only every 7th row; or every 61, which never does here), equal
    /// byte for byte the same rows decoded from the same picture without restart markers (the
    /// same coefficients: today's decode), for 4:4:4, 4:2:2 (the C920's MJPEG) and 4:2:0; the
    /// other rows of the output are left alone; and the decodes that could start below the top did.
    #[test]
    fn decodes_entered_at_a_restart_marker_equal_the_whole_decode_exactly() {
        let (mut plain_d, mut dri_d) = (TurboDecoder::new().unwrap(), TurboDecoder::new().unwrap());
        for subsamp in [
            tj::TJSAMP_TJSAMP_444,
            tj::TJSAMP_TJSAMP_422,
            tj::TJSAMP_TJSAMP_420,
        ] {
            let plain = encode(subsamp, 0);
            for (param, value) in [
                (tj::TJPARAM_TJPARAM_RESTARTROWS, 1),
                (tj::TJPARAM_TJPARAM_RESTARTROWS, 2),
                (tj::TJPARAM_TJPARAM_RESTARTBLOCKS, 7),
                (tj::TJPARAM_TJPARAM_RESTARTBLOCKS, 61),
            ] {
                let dri = encode_with(subsamp, param, value);
                assert!(has_dri(&dri) && !has_dri(&plain));
                let before = dri_d.restart_entries();
                let label = format!("{subsamp} {param}={value}");
                compare_bands(&mut plain_d, &plain, &mut dri_d, &dri, &label);
                compare_regions(&mut plain_d, &plain, &mut dri_d, &dri, &label);
                let entered = dri_d.restart_entries() - before;
                // Every 61 MCUs (45 or 90 per row) begins a row of MCUs only every 61st row: never
                // below the top in this frame.
                let aligned = !(param == tj::TJPARAM_TJPARAM_RESTARTBLOCKS && value == 61);
                assert_eq!(entered > 0, aligned, "{label}: {entered}");
            }
            assert_eq!(plain_d.restart_entries(), 0);
        }
    }

    /// Bands of rows starting on, just after and between rows of MCUs, ending on and between them
    /// (the upsampling of the last row may need the row of MCUs below), and at the bottom.
    const BANDS: [(usize, usize); 12] = [
        (0, 100),
        (32, 64),
        (100, 128),
        (8, 40),
        (16, 40),
        (17, 60),
        (31, 33),
        (96, 250),
        (133, 301),
        (300, 480),
        (470, 480),
        (479, 480),
    ];

    /// Every band of [`BANDS`] at every scale: the same bytes from both frames (the rest of the
    /// output holding the same whole scaled decode).
    fn compare_bands(
        plain_d: &mut TurboDecoder,
        plain: &[u8],
        dri_d: &mut TurboDecoder,
        dri: &[u8],
        label: &str,
    ) {
        for k in [1usize, 2, 4, 8] {
            for rows in BANDS {
                let (mut want, mut got) = (rgb(0, 0), rgb(0, 0));
                for (d, jpeg, out) in [
                    (&mut *plain_d, plain, &mut want),
                    (&mut *dri_d, dri, &mut got),
                ] {
                    d.decode_scaled(jpeg, k, out).unwrap();
                    out.data.fill(7);
                    d.decode_scaled_rows(jpeg, k, Some(rows), out).unwrap();
                }
                let d = diff(&want, &got);
                assert!(want == got, "{label} 1/{k} rows {rows:?}: differs by {d:?}");
            }
        }
    }

    /// Full-resolution regions over the rows of [`BANDS`]: the same bytes from both frames.
    fn compare_regions(
        plain_d: &mut TurboDecoder,
        plain: &[u8],
        dri_d: &mut TurboDecoder,
        dri: &[u8],
        label: &str,
    ) {
        for (y0, y1) in BANDS {
            let r = Rect {
                x: 200 + y0 % 37,
                y: y0,
                w: 150,
                h: y1 - y0,
            };
            let (mut want, mut got) = (rgb(720, 480), rgb(720, 480));
            let a = plain_d.decode_region(plain, Some(r), &mut want).unwrap();
            let b = dri_d.decode_region(dri, Some(r), &mut got).unwrap();
            assert_eq!(a, b);
            assert!(want == got, "{label} region {r:?}");
        }
    }

    /// The offset of the first entropy-coded byte (after the SOS segment) of a JPEG.
    fn scan_start(jpeg: &[u8]) -> usize {
        let sos = jpeg.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
        sos + 2 + ((jpeg[sos + 2] as usize) << 8 | jpeg[sos + 3] as usize)
    }

    /// `jpeg` with its entropy-coded bytes from the scan's start to `end` scrambled, leaving every
    /// 0xFF and the byte after it (stuffing and markers) in place.
    fn scramble(jpeg: &[u8], end: usize) -> Vec<u8> {
        let mut out = jpeg.to_vec();
        for i in scan_start(jpeg)..end {
            if jpeg[i] != 0xFF && jpeg[i - 1] != 0xFF {
                out[i] = 0xFE ^ (i as u8 & 0x11);
            }
        }
        out
    }

    /// The mirror of `a_band_never_reads_the_rows_below_it`: a band decoded from a frame with
    /// restart markers never reads the rows above its restart segment either. Its entropy data
    /// above row 160 scrambled, the band 200..260 still decodes exactly as from the clean frame,
    /// while the same damage to a frame without restart markers spoils the band (or is an error),
    /// and the whole damaged frame is spoilt too.
    #[test]
    fn a_band_of_a_frame_with_restart_markers_never_reads_the_rows_above_it() {
        let mut d = TurboDecoder::new().unwrap();
        for subsamp in [tj::TJSAMP_TJSAMP_422, tj::TJSAMP_TJSAMP_420] {
            let (plain, dri) = (encode(subsamp, 0), encode(subsamp, 1));
            // Row 160 is MCU row 20 (4:2:2, 8 rows) or 10 (4:2:0, 16 rows): the marker before
            // restart segment 20 or 10.
            let seg = if subsamp == tj::TJSAMP_TJSAMP_422 {
                20
            } else {
                10
            };
            let marker = (0..dri.len() - 1)
                .filter(|&i| dri[i] == 0xFF && (0xD0..=0xD7).contains(&dri[i + 1]))
                .nth(seg - 1)
                .unwrap();
            let damaged = scramble(&dri, marker);
            let fraction =
                (marker - scan_start(&dri)) as f64 / (dri.len() - scan_start(&dri)) as f64;
            let plain_end = scan_start(&plain)
                + ((plain.len() - scan_start(&plain)) as f64 * fraction) as usize;
            let damaged_plain = scramble(&plain, plain_end);
            for k in [1usize, 2] {
                let band = |d: &mut TurboDecoder, jpeg: &[u8]| {
                    let mut out = rgb(0, 0);
                    d.decode_scaled(&dri, k, &mut out).unwrap();
                    out.data.fill(7);
                    d.decode_scaled_rows(jpeg, k, Some((200, 260)), &mut out)
                        .map(|_| out)
                };
                let clean = band(&mut d, &dri).unwrap();
                let before = d.restart_entries();
                assert!(band(&mut d, &damaged).unwrap() == clean, "{subsamp} 1/{k}");
                assert_eq!(d.restart_entries(), before + 1);
                let spoilt = band(&mut d, &damaged_plain);
                assert!(spoilt.map_or(true, |b| b != clean), "{subsamp} 1/{k}");
                let (mut a, mut b) = (rgb(0, 0), rgb(0, 0));
                d.decode_scaled(&dri, k, &mut a).unwrap();
                let whole = d.decode_scaled(&damaged, k, &mut b);
                assert!(whole.is_err() || a != b, "{subsamp} 1/{k}");
            }
        }
    }

    /// Frames with restart markers cut short (with or without an end-of-image marker after the
    /// cut) are errors or, for a band above the cut, decoded as without restart markers; never a
    /// crash; and a good frame decodes exactly afterwards.
    #[test]
    fn damaged_frames_with_restart_markers_are_errors_not_crashes() {
        let mut d = TurboDecoder::new().unwrap();
        let dri = encode(tj::TJSAMP_TJSAMP_422, 1);
        let mut img = rgb(0, 0);
        let mut good = rgb(0, 0);
        d.decode_scaled_rows(&dri, 2, Some((300, 400)), &mut good)
            .unwrap();
        // Cut short, with or without an end-of-image marker.
        for len in [dri.len() / 2, dri.len() * 9 / 10, dri.len() - 3] {
            let mut cut = dri[..len].to_vec();
            assert!(d
                .decode_scaled_rows(&cut, 2, Some((300, 400)), &mut img)
                .is_err());
            cut.extend_from_slice(&[0xFF, 0xD9]);
            assert!(d.decode_scaled(&cut, 2, &mut img).is_err());
            let _ = d.decode_scaled_rows(&cut, 2, Some((300, 400)), &mut img);
            let _ = d.decode_region(
                &cut,
                Some(Rect {
                    x: 0,
                    y: 300,
                    w: 64,
                    h: 64,
                }),
                &mut img,
            );
        }
        let mut again = rgb(0, 0);
        d.decode_scaled_rows(&dri, 2, Some((300, 400)), &mut again)
            .unwrap();
        assert!(again.data[..] == good.data[..]);
    }

    /// Restart markers out of sequence (one renumbered, one removed, one added) or a DRI interval
    /// the markers do not follow: errors, whether decoded whole, as a band or as a region below
    /// the damage; garbage over the data is never a crash.
    #[test]
    fn frames_with_restart_markers_out_of_sequence_are_errors() {
        let mut d = TurboDecoder::new().unwrap();
        let dri = encode(tj::TJSAMP_TJSAMP_422, 1);
        let mut img = rgb(0, 0);
        // A restart marker renumbered, one removed, one added, and the DRI interval changed.
        let markers: Vec<usize> = (0..dri.len() - 1)
            .filter(|&i| dri[i] == 0xFF && (0xD0..=0xD7).contains(&dri[i + 1]))
            .collect();
        let mut renumbered = dri.clone();
        renumbered[markers[30] + 1] ^= 1;
        let mut removed = dri.clone();
        removed.drain(markers[30]..markers[30] + 2);
        let mut added = dri.clone();
        added.splice(markers[30]..markers[30], [0xFF, 0xD0]);
        let mut interval = dri.clone();
        let dri_at = dri.windows(2).position(|w| w == [0xFF, 0xDD]).unwrap();
        interval[dri_at + 5] ^= 0x10;
        for bad in [&renumbered, &removed, &added, &interval] {
            assert!(d.decode_scaled(bad, 2, &mut img).is_err());
            assert!(d
                .decode_scaled_rows(bad, 2, Some((300, 400)), &mut img)
                .is_err());
            assert!(d
                .decode_region(
                    bad,
                    Some(Rect {
                        x: 0,
                        y: 300,
                        w: 64,
                        h: 64
                    }),
                    &mut img
                )
                .is_err());
        }
        // Garbage over the data: whatever comes out, no crash.
        let mut garbage = dri.clone();
        for b in garbage.iter_mut().skip(900).step_by(7).take(5000) {
            *b = 0xFF;
        }
        for y in [0, 100, 300] {
            let _ = d.decode_scaled_rows(&garbage, 2, Some((y, y + 50)), &mut img);
        }
    }

    /// A band and then regions of the same frame scan its entropy data once, even from another
    /// buffer (as the MJPEG decoder keeps a copy for the regions); the next frame is scanned anew.
    #[test]
    fn a_frame_is_scanned_for_its_restart_markers_once() {
        let mut d = TurboDecoder::new().unwrap();
        let (a, b) = (
            encode(tj::TJSAMP_TJSAMP_422, 1),
            encode(tj::TJSAMP_TJSAMP_420, 1),
        );
        let copy = a.clone();
        let mut img = rgb(0, 0);
        d.decode_scaled_rows(&a, 4, Some((0, 100)), &mut img)
            .unwrap();
        assert_eq!(d.restarts.scans(), 0, "a band at the top needs no markers");
        d.decode_scaled_rows(&a, 4, Some((200, 300)), &mut img)
            .unwrap();
        let mut full = rgb(720, 480);
        for y in [100, 250, 400] {
            let r = Rect {
                x: 64,
                y,
                w: 80,
                h: 60,
            };
            d.decode_region(&copy, Some(r), &mut full).unwrap();
        }
        assert_eq!((d.restarts.scans(), d.restart_entries()), (1, 4));
        d.decode_scaled_rows(&b, 4, Some((200, 300)), &mut img)
            .unwrap();
        assert_eq!(d.restarts.scans(), 2);
    }

    /// Once grown, the buffers of decodes entered at restart markers are reused, never
    /// reallocated: frames of one size in turn, bands and regions at many rows.
    #[test]
    fn restart_buffers_are_not_reallocated_once_grown() {
        let mut d = TurboDecoder::new().unwrap();
        let frames = [
            encode(tj::TJSAMP_TJSAMP_422, 1),
            encode(tj::TJSAMP_TJSAMP_422, 2),
        ];
        let (mut band, mut full) = (rgb(0, 0), rgb(720, 480));
        let mut pass = |d: &mut TurboDecoder| {
            for (n, jpeg) in frames.iter().enumerate() {
                for y in [40, 200, 460] {
                    d.decode_scaled_rows(jpeg, 2, Some((y, y + 20)), &mut band)
                        .unwrap();
                    let r = Rect {
                        x: 16 * n,
                        y: y + 3,
                        w: 64,
                        h: 16,
                    };
                    d.decode_region(jpeg, Some(r), &mut full).unwrap();
                }
            }
        };
        pass(&mut d);
        let buffers =
            |d: &TurboDecoder| (d.slice.as_ptr(), d.slice.capacity(), d.restarts.buffers());
        let grown = buffers(&d);
        for _ in 0..3 {
            pass(&mut d);
            assert_eq!(buffers(&d), grown);
        }
        assert_eq!(d.restart_entries(), 4 * 12);
    }

    /// A frame rewritten with restart markers has the same pixels, and a DRI segment.
    #[test]
    fn restart_markers_can_be_added_losslessly() {
        let mut d = TurboDecoder::new().unwrap();
        let plain = encode(tj::TJSAMP_TJSAMP_444, 0);
        let dri = d.with_restart_rows(&plain, 1).unwrap();
        assert!(has_dri(&dri) && !has_dri(&plain));
        let (mut a, mut b) = (rgb(0, 0), rgb(0, 0));
        d.decode_region(&plain, None, &mut a).unwrap();
        d.decode_region(&dri, None, &mut b).unwrap();
        assert!(a == b);
        assert!(!has_dri(&d.with_restart_rows(&plain, 0).unwrap()));
        assert!(d.with_restart_rows(&plain[..100], 1).is_err());
        // The transform handle reads coefficients as before.
        #[cfg(feature = "experimental")]
        d.read_coefficients(&dri, &mut Coefficients::default(), true)
            .unwrap();
    }

    #[cfg(feature = "experimental")]
    #[test]
    fn damaged_frames_are_errors_not_crashes() {
        let mut d = TurboDecoder::new().unwrap();
        let mut c = Coefficients::default();
        assert!(d.read_coefficients(&[], &mut c, true).is_err());
        let jpeg = encode(tj::TJSAMP_TJSAMP_422, 0);
        assert!(d
            .read_coefficients(&jpeg[..jpeg.len() / 2], &mut c, true)
            .is_err());
        let mut garbage = jpeg.clone();
        for b in garbage.iter_mut().skip(900).step_by(7).take(3000) {
            *b = 0x5A;
        }
        if d.read_coefficients(&garbage, &mut c, true).is_ok() {
            let mut img = rgb(720, 480);
            c.region_into(Rect::full(720, 480), &mut img).unwrap();
        }
        // A good frame after a bad one decodes again.
        d.read_coefficients(&jpeg, &mut c, true).unwrap();
    }
}
