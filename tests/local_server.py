"""A page server on 127.0.0.1 for the browser consumer tests (three.js in headless Chromium)."""
from __future__ import annotations

import contextlib
import functools
import http.server
import os
import threading
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def serve_pages(root: Path, files_dir: Path) -> Iterator[str]:
    """Serve `root` (pages and node_modules) and, under /files/, the files in `files_dir`;
    yields the base URL and stops the server on exit."""

    class Handler(http.server.SimpleHTTPRequestHandler):
        extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map,
                          ".js": "text/javascript", ".mjs": "text/javascript"}

        def translate_path(self, path):
            path = path.split("?", 1)[0]
            if path.startswith("/files/"):
                return os.path.join(str(files_dir), os.path.basename(path))
            return super().translate_path(path)

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Handler, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
