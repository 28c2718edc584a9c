//! The detector's shared types: a search, a found circle and a verified candidate.

use super::image::Rect;
use super::verifier::Features;
use serde::Serialize;

/// Where and how finely to look: a rectangle of the frame, a subsampling step and a radius range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    /// The part of the frame to search.
    pub rect: Rect,
    /// Every `step`-th pixel of every `step`-th row is classified.
    pub step: usize,
    /// Smallest radius (full-frame pixels).
    pub r_min: f32,
    /// Largest radius (full-frame pixels).
    pub r_max: f32,
    /// Centre candidates to examine.
    pub max_candidates: usize,
    /// The pass runs only around the pixels its mask, sampled at half resolution, finds
    /// ball-coloured (a whole-frame search's full-resolution pass; `detector.seed_fine_pass`).
    pub seeded: bool,
}

/// A detected ball, in full-frame pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Circle {
    /// Centre column (OpenCV convention: the centre of the top-left pixel is 0, 0).
    pub x: f32,
    /// Centre row.
    pub y: f32,
    /// Radius.
    pub r: f32,
    /// Overall confidence, 0..1.
    pub score: f32,
    /// Supporting edges over the circumference.
    pub support: f32,
    /// Fraction of angular sectors with support.
    pub coverage: f32,
    /// Ball-coloured fraction inside.
    pub fill: f32,
    /// Ball-coloured fraction in the ring outside.
    pub ring: f32,
    /// Mean SVM decision value inside.
    pub pinkness: f32,
    /// Fraction of the edges near the circle that lie on it.
    pub purity: f32,
    /// Fraction of the full-resolution rays whose colour boundary lies on the final circle.
    pub roundness: f32,
    /// The verifier's probability that this is the ball ([`super::verifier::Verifier::p_ball`]; 0 until verified).
    pub p_ball: f32,
}

/// A refined candidate with the features the verifier judged it on.
#[derive(Debug, Clone, Copy)]
pub struct Scored {
    /// The circle, its `p_ball` set.
    pub circle: Circle,
    /// Its features.
    pub features: Features,
}
