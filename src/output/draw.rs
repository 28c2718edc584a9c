//! The marks drawn on overlay frames (`track --overlay`, the virtual flight's overlays): one
//! drawer for both, clipped to the image.

use image::{Rgb, RgbImage};

/// One pixel at `(x, y)` rounded, when it is inside the image.
pub fn dot(img: &mut RgbImage, x: f64, y: f64, c: [u8; 3]) {
    let (x, y) = (x.round(), y.round());
    if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

/// A circle's outline of radius `r` around `(cx, cy)`.
pub fn circle(img: &mut RgbImage, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
    let n = (std::f64::consts::TAU * r * 2.0).max(16.0) as usize;
    for i in 0..n {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        dot(img, cx + r * a.cos(), cy + r * a.sin(), c);
    }
}

/// A cross of arms `half` pixels long at `(cx, cy)`.
pub fn cross(img: &mut RgbImage, cx: f64, cy: f64, half: i32, c: [u8; 3]) {
    let (x, y) = (cx.round(), cy.round());
    for d in -half..=half {
        dot(img, x + d as f64, y, c);
        dot(img, x, y + d as f64, c);
    }
}

/// A rectangle's outline, `w` x `h` from `(x, y)`.
pub fn rect(img: &mut RgbImage, x: f64, y: f64, w: f64, h: f64, c: [u8; 3]) {
    for i in 0..w.max(0.0) as usize {
        dot(img, x + i as f64, y, c);
        dot(img, x + i as f64, y + h - 1.0, c);
    }
    for j in 0..h.max(0.0) as usize {
        dot(img, x, y + j as f64, c);
        dot(img, x + w - 1.0, y + j as f64, c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_land_where_asked_and_nothing_is_drawn_outside_the_image() {
        let mut img = RgbImage::new(40, 30);
        circle(&mut img, 20.0, 15.0, 10.0, [0, 255, 0]);
        assert_eq!(img.get_pixel(30, 15).0, [0, 255, 0]);
        assert_eq!(img.get_pixel(20, 15).0, [0, 0, 0], "an outline, not a disc");
        cross(&mut img, 20.0, 15.0, 3, [255, 0, 0]);
        assert_eq!(img.get_pixel(23, 15).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(24, 15).0, [0, 0, 0]);
        rect(&mut img, 0.0, 0.0, 40.0, 30.0, [0, 0, 255]);
        assert_eq!(img.get_pixel(39, 29).0, [0, 0, 255]);
        // Partly or wholly outside: clipped, no panic.
        circle(&mut img, -5.0, 100.0, 50.0, [1, 2, 3]);
        rect(&mut img, 35.0, 25.0, 20.0, 20.0, [1, 2, 3]);
        dot(&mut img, f64::NAN, 3.0, [1, 2, 3]);
    }
}
