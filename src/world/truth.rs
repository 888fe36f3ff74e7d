//! Collision truth (placeholder).
pub struct Truth;
pub struct TruthParams;
pub struct TruthStep;
pub struct TruthSummary;
