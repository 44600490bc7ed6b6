//! The page, embedded: HTML, script, style and icon, served with headers that let it load
//! nothing but itself.

use axum::http::header::{self, HeaderMap, HeaderValue};
use axum::response::{IntoResponse, Response};

/// One embedded file and its type.
pub struct Asset {
    pub body: &'static str,
    pub mime: &'static str,
}

pub const INDEX: Asset = Asset { body: include_str!("assets/index.html"), mime: "text/html; charset=utf-8" };
pub const APP_JS: Asset = Asset { body: include_str!("assets/app.js"), mime: "text/javascript; charset=utf-8" };
pub const STYLE: Asset = Asset { body: include_str!("assets/style.css"), mime: "text/css; charset=utf-8" };
pub const ICON: Asset = Asset { body: include_str!("assets/favicon.svg"), mime: "image/svg+xml" };

/// The page may load its own files and open its own WebSocket, nothing else; no frame may
/// embed it.
pub const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; \
                       connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

pub fn page(a: Asset) -> Response {
    ([(header::CONTENT_TYPE, a.mime), (header::CACHE_CONTROL, "no-cache")], a.body).into_response()
}

/// The headers of every response.
pub fn secure(h: &mut HeaderMap) {
    h.insert(header::CONTENT_SECURITY_POLICY, HeaderValue::from_static(CSP));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
}
