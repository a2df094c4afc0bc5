//! The one font of every drawing: DejaVu Sans, bundled (Bitstream Vera licence, see
//! assets/fonts/LICENSE-DejaVu.txt), so nothing depends on the system's fonts.

use std::sync::OnceLock;

use std::sync::Once;

use ab_glyph::FontRef;
use plotters::style::FontStyle;

/// The font file's bytes.
pub static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The name under which the font is registered with plotters, the one family every chart
/// uses (SVGs draw its outlines, so no viewer looks the name up).
pub const FONT: &str = "DejaVu Sans";

/// Registers the font with plotters (once per process); the charts' drawing calls it.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_err() {
            panic!("the embedded font assets/fonts/DejaVuSans.ttf is not a valid TrueType font");
        }
    });
}

/// The bundled font, parsed once, for metrics, outlines and rasterising.
pub fn font() -> &'static FontRef<'static> {
    static FONT_REF: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT_REF.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("the bundled font is valid"))
}
