"""The browser viewer (`fapplayer view`): a local server (server.py) for a page (page.py,
static/) that plays the exported glTF in three.js (vendored: static/three/, VENDOR.md), and a
headless Chromium driver for its tests (headless.py)."""
