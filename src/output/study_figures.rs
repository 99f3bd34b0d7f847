//! Figures of a parametric study: each summary quantity against each varied key.

use std::io;

use super::figures::Figure;
use super::study::StudyManifest;

/// A figure drawn as SVG (in `figure`) and PNG bytes.
pub struct RenderedFigure {
    pub figure: Figure,
    pub png: Vec<u8>,
}

/// Draws the study's summary figures (nothing written).
pub fn render(manifest: &StudyManifest) -> io::Result<Vec<RenderedFigure>> {
    let _ = manifest;
    Ok(Vec::new())
}
