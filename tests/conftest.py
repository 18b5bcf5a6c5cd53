from __future__ import annotations

import importlib.util
import json
import sys
import threading
from contextlib import contextmanager
from http.server import ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from dualgraph import generate_scenario

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels():
    """Compile (or load from the on-disk cache) the batch-evaluation kernels once, before any test: on a
    fresh checkout the first compile (~10 s) would otherwise land inside whichever test decides first (and
    in its timed progress lines)."""
    from dualgraph.physics.timeline.batch import warm_up

    warm_up()


def error_of(fn, *args, **kw) -> tuple[str, str]:
    """``(field, reason)`` of the :class:`~dualgraph.physics.errors.ValidationError` that ``fn(*args, **kw)``
    raises (the test fails if it raises none)."""
    from dualgraph.physics.errors import ValidationError

    with pytest.raises(ValidationError) as e:
        fn(*args, **kw)
    return e.value.field, e.value.reason


def load_script(name: str):
    """``scripts/<name>.py`` as a module (registered in ``sys.modules`` under ``name``), to call its
    functions and ``main(argv)`` in-process."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def load_cases(name: str) -> list[dict]:
    """Golden cases copied from the shared fixtures (``tests/data`` keeps a clone self-contained)."""
    return json.loads((DATA / name).read_text())["cases"]


@pytest.fixture(scope="module")
def shipped():
    """The shipped checkpoint's policy (``checkpoints/default.pt``), loaded once per test module."""
    import torch

    from dualgraph.nn.policy import DualGraphPolicy

    torch.manual_seed(0)
    return DualGraphPolicy.from_checkpoint("checkpoints/default.pt")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def scenario56():
    """A default-sized scenario: N = 5, M = 6, C = 0.5."""
    return generate_scenario(np.random.default_rng(7), 5, 6, 0.5)


@contextmanager
def local_http_server(handler, **state):
    """A threaded HTTP server on a free local port for ``handler``; ``state`` becomes attributes of the
    server (the handler reads them as ``self.server.<name>``); ``.base_url`` is its ``/v1`` URL."""
    srv = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    srv.daemon_threads = True
    srv.block_on_close = False
    for k, v in state.items():
        setattr(srv, k, v)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    srv.base_url = f"http://127.0.0.1:{srv.server_address[1]}/v1"
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()
