//! The pages' static files, embedded in the binary: no build step, nothing fetched at run
//! time, works offline.

/// One embedded file.
#[derive(Debug, Clone, Copy)]
pub struct Asset {
    /// URL path it is served at, e.g. `/`.
    pub path: &'static str,
    /// The `Content-Type` header sent with it.
    pub content_type: &'static str,
    /// The file's text.
    pub body: &'static str,
}

/// Every file served, by URL path.
pub const ASSETS: &[Asset] = &[
    Asset {
        path: "/",
        content_type: "text/html; charset=utf-8",
        body: include_str!("../assets/driver.html"),
    },
    Asset {
        path: "/experimenter",
        content_type: "text/html; charset=utf-8",
        body: include_str!("../assets/experimenter.html"),
    },
    Asset {
        path: "/assets/common.js",
        content_type: "text/javascript; charset=utf-8",
        body: include_str!("../assets/common.js"),
    },
    Asset {
        path: "/assets/driver.js",
        content_type: "text/javascript; charset=utf-8",
        body: include_str!("../assets/driver.js"),
    },
    Asset {
        path: "/assets/experimenter.js",
        content_type: "text/javascript; charset=utf-8",
        body: include_str!("../assets/experimenter.js"),
    },
    Asset {
        path: "/assets/view.css",
        content_type: "text/css; charset=utf-8",
        body: include_str!("../assets/view.css"),
    },
];

/// The file served at `path`.
pub fn find(path: &str) -> Option<&'static Asset> {
    ASSETS.iter().find(|a| a.path == path)
}
