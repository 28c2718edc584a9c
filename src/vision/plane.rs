//! A single-channel 2-D buffer that the kernels read and write, reused from frame to frame.

/// `h` rows of `w` values of `T`, row-major, no padding.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plane<T> {
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
    /// Values, `w * h` of them.
    pub data: Vec<T>,
}

impl<T: Copy + Default> Plane<T> {
    /// A plane of `w` x `h` default values.
    pub fn new(w: usize, h: usize) -> Self {
        Plane {
            w,
            h,
            data: vec![T::default(); w * h],
        }
    }

    /// Resizes to `w` x `h` (reusing the allocation when it is big enough) and fills with the default.
    pub fn reset(&mut self, w: usize, h: usize) {
        self.w = w;
        self.h = h;
        self.data.clear();
        self.data.resize(w * h, T::default());
    }

    /// The value at `(x, y)`.
    #[inline(always)]
    pub fn at(&self, x: usize, y: usize) -> T {
        self.data[y * self.w + x]
    }

    /// Row `y`.
    #[inline(always)]
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.w..(y + 1) * self.w]
    }

    /// Row `y`, mutable.
    #[inline(always)]
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        &mut self.data[y * self.w..(y + 1) * self.w]
    }
}
