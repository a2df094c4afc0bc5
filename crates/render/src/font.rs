//! The one font of every drawing: DejaVu Sans, bundled (Bitstream Vera licence, see
//! assets/fonts/LICENSE-DejaVu.txt), so nothing depends on the system's fonts.

use std::sync::OnceLock;

use ab_glyph::FontRef;

/// The font file's bytes.
pub static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The bundled font, parsed once, for metrics, outlines and rasterising.
pub fn font() -> &'static FontRef<'static> {
    static FONT_REF: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT_REF.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("the bundled font is valid"))
}
