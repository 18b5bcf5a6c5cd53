"""Text to task graph with an OpenAI-compatible chat-completions endpoint (paper Sec. IV-B), stdlib only.

The model's reply is untrusted data: it is parsed with :func:`dualgraph.physics.jsonio.parse_json` (the
bounded, strict JSON reader of every input file) and validated by :meth:`TaskGraph.from_dict`, never
executed. An invalid reply (not
JSON, nested too deeply, a number out of range, or failing validation) is answered with a user message
holding the error, up to ``max_retries`` times. Transport problems (timeout, HTTP error, unreachable server,
a redirect to a non-http(s) URL, malformed response envelope) raise :class:`LLMError` at once, without
retries.

``timeout`` is a total deadline per HTTP request: connecting, sending, the response headers and the body
(every socket read waits at most until the deadline; a server that dribbles bytes is cut off). Name
resolution and a TLS handshake are bounded per operation only.

The API key is read from the environment variable ``api_key_env`` (default ``DUALGRAPH_LLM_API_KEY``) when a
request is sent; if it is unset or empty no ``Authorization`` header is sent (local servers). A key holding a
control character (e.g. a line break) or a character outside Latin-1 cannot be sent in an HTTP header and
raises :class:`LLMError` naming ``api_key``.
"""

from __future__ import annotations

import http.client
import io
import json
import math
import os
import time
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from typing import Any

from dualgraph.language.schema import TASK_GRAPH_JSON_SCHEMA, TaskGraph
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.jsonio import parse_json

DEFAULT_API_KEY_ENV = "DUALGRAPH_LLM_API_KEY"
_ECHO_LIMIT = 4000  # characters of a bad reply echoed back to the model

SYSTEM_PROMPT = """You convert a mission description for a team of sensing UAVs into a task graph.
Reply with one JSON object only (no prose, no code fences) that follows this JSON Schema:
{schema}
Rules:
- One task per place to sense or analyse; "name" is a short unique identifier (e.g. "A", "bridge").
- "center" is [x, y] in metres in a {ax:g} m x {ay:g} m area with the origin at the lower-left corner.
- Units: radius m, data Mbit, cycles_per_bit Gcycles/Mbit, deadline s. Leave out a field that the user does
  not give (the defaults are used).
- "deps": ["A", "B"] means task B can only start after task A has finished. Use only names of your tasks; the
  dependencies must not form a cycle.
- "description": a few words saying what the task does."""


class LLMError(RuntimeError):
    """The language model could not be used: timeout, HTTP error, bad response or no valid graph."""


@dataclass(frozen=True)
class LLMClient:
    """An OpenAI-compatible chat-completions client (``POST {base_url}/chat/completions``).

    Attributes:
        base_url: e.g. ``https://api.openai.com/v1`` or ``http://127.0.0.1:8000/v1`` (http or https only).
        model: model name sent with each request.
        api_key_env: environment variable holding the API key (read per request; unset: no auth header).
        timeout: seconds per HTTP request, a total deadline (finite, > 0).
        max_retries: extra attempts after an invalid reply (so at most ``1 + max_retries`` requests).
        temperature: sampling temperature.
        area: (width, height) of the mission area in m, stated in the system prompt.
        max_response_bytes: a larger HTTP response is refused.
    """

    base_url: str = "http://127.0.0.1:8000/v1"
    model: str = "qwen-vl-plus"
    api_key_env: str = DEFAULT_API_KEY_ENV
    timeout: float = 30.0
    max_retries: int = 2
    temperature: float = 0.0
    area: tuple[float, float] = (100.0, 100.0)
    max_response_bytes: int = 1_000_000

    def __post_init__(self) -> None:
        """Validate the configuration; a bad field raises :class:`ValueError` naming it."""
        if not isinstance(self.base_url, str):
            raise ValueError(f"base_url: must be a string, got {type(self.base_url).__name__}")
        try:
            parts = urllib.parse.urlsplit(self.base_url)
            parts.port  # noqa: B018 (parses the port; a bad one raises ValueError)
        except ValueError as e:
            raise ValueError(f"base_url: not a valid URL ({e}), got {self.base_url!r}") from None
        if parts.scheme not in ("http", "https"):
            raise ValueError(f"base_url: must be an http(s) URL, got {self.base_url!r}")
        if not parts.hostname:
            raise ValueError(f"base_url: has no host, got {self.base_url!r}")
        if isinstance(self.timeout, bool) or not isinstance(self.timeout, (int, float)):
            raise ValueError(f"timeout: must be a number of seconds, got {self.timeout!r}")
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise ValueError(f"timeout: must be a finite number of seconds > 0, got {self.timeout!r}")
        if isinstance(self.max_retries, bool) or not isinstance(self.max_retries, int):
            raise ValueError(f"max_retries: must be an integer, got {self.max_retries!r}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries: must be >= 0, got {self.max_retries!r}")

    @property
    def url(self) -> str:
        return self.base_url.rstrip("/") + "/chat/completions"

    def system_prompt(self) -> str:
        schema = json.dumps(TASK_GRAPH_JSON_SCHEMA, indent=1)
        return SYSTEM_PROMPT.format(schema=schema, ax=self.area[0], ay=self.area[1])

    def chat(self, messages: list[dict[str, str]]) -> str:
        """Send one chat-completions request; return the assistant message's content."""
        body = {
            "model": self.model,
            "messages": messages,
            "temperature": self.temperature,
            "response_format": {"type": "json_object"},
        }
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        key = self.api_key()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        req = urllib.request.Request(self.url, data=json.dumps(body).encode(), headers=headers, method="POST")
        opener = _opener(time.monotonic() + self.timeout)
        try:
            with opener.open(req, timeout=self.timeout) as resp:
                raw = resp.read(self.max_response_bytes + 1)
        except urllib.error.HTTPError as e:
            detail = e.read(300).decode("utf-8", "replace").strip()
            raise LLMError(f"HTTP {e.code} {e.reason} from {self.url}: {detail}") from None
        except TimeoutError:
            raise LLMError(f"request to {self.url} timed out after {self.timeout:g} s") from None
        except urllib.error.URLError as e:
            if isinstance(e.reason, TimeoutError):
                raise LLMError(f"request to {self.url} timed out after {self.timeout:g} s") from None
            raise LLMError(f"cannot reach {self.url}: {e.reason}") from None
        except (OSError, http.client.HTTPException) as e:
            if isinstance(e, TimeoutError) or isinstance(getattr(e, "reason", None), TimeoutError):
                raise LLMError(f"request to {self.url} timed out after {self.timeout:g} s") from None
            raise LLMError(f"connection to {self.url} failed: {e!r}") from None
        if len(raw) > self.max_response_bytes:
            raise LLMError(f"response from {self.url} exceeds {self.max_response_bytes} bytes")
        try:
            content = json.loads(raw)["choices"][0]["message"]["content"]
        except (ValueError, KeyError, IndexError, TypeError):
            raise LLMError(f"malformed chat-completions response from {self.url}: {raw[:200]!r}") from None
        if not isinstance(content, str):
            raise LLMError(f"malformed chat-completions response from {self.url}: content is not a string")
        return content

    def api_key(self) -> str:
        """The API key from ``api_key_env`` ("" when unset); :class:`LLMError` naming ``api_key`` when it
        cannot be sent in an HTTP header (a control character such as a line break, or a non-Latin-1
        character). The key itself is never echoed."""
        key = os.environ.get(self.api_key_env, "")
        for pos, c in enumerate(key):
            if ord(c) < 32 or ord(c) == 127:
                raise LLMError(
                    f"api_key: the value of ${self.api_key_env} holds a control character "
                    f"(U+{ord(c):04X} at position {pos}), e.g. a line break; an HTTP header cannot carry it"
                )
            if ord(c) > 255:
                raise LLMError(
                    f"api_key: the value of ${self.api_key_env} holds the non-Latin-1 character "
                    f"U+{ord(c):04X} at position {pos}; an HTTP header cannot carry it"
                )
        return key

    def text_to_graph(self, text: str) -> TaskGraph:
        """Ask the model for the task graph of ``text``; validate it, feeding errors back on failure."""
        messages = [{"role": "system", "content": self.system_prompt()}, {"role": "user", "content": text}]
        error = ""
        for _ in range(1 + self.max_retries):
            reply = self.chat(messages)
            try:
                data = parse_json(_strip_fence(reply), "reply")
            except ValidationError as e:
                error = f"not valid JSON ({e.reason})"
            else:
                try:
                    return TaskGraph.from_dict(data)
                except ValidationError as e:
                    error = f"invalid task graph: {e}"
            messages.append({"role": "assistant", "content": reply[:_ECHO_LIMIT]})
            messages.append(
                {
                    "role": "user",
                    "content": f"Your reply was {error}. Reply with the corrected JSON object only.",
                }
            )
        raise LLMError(f"no valid task graph after {1 + self.max_retries} attempts; last reply was {error}")


def _strip_fence(reply: str) -> str:
    """Drop a Markdown code fence around the JSON, which some models add despite the instructions."""
    s = reply.strip()
    if s.startswith("```") and s.endswith("```") and len(s) >= 6:
        s = s[3:-3]
        if s.lower().startswith("json"):
            s = s[4:]
    return s


# ---------------------------------------------------------------------------------------------- transport
class _DeadlineReader(io.RawIOBase):
    """A socket's raw reader whose every read waits at most until ``deadline`` (``time.monotonic``)."""

    def __init__(self, raw: Any, sock: Any, deadline: float):
        self._raw, self._sock, self._deadline = raw, sock, deadline

    def readable(self) -> bool:
        return True

    def readinto(self, b: Any) -> int:
        left = self._deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("deadline passed")
        self._sock.settimeout(left)
        return self._raw.readinto(b)

    def close(self) -> None:
        self._raw.close()
        super().close()


class _DeadlineSocket:
    """Wraps a connected socket: sends and reads (through :meth:`makefile`) end at the deadline."""

    def __init__(self, sock: Any, deadline: float):
        self._sock, self._deadline = sock, deadline

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sock, name)

    def _arm(self) -> None:
        left = self._deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("deadline passed")
        self._sock.settimeout(left)

    def sendall(self, data: Any, *args: Any) -> None:
        self._arm()
        self._sock.sendall(data, *args)

    def makefile(self, mode: str = "rb", *args: Any, **kwargs: Any) -> io.BufferedReader:
        if mode != "rb":  # pragma: no cover (http.client reads responses in "rb" only)
            return self._sock.makefile(mode, *args, **kwargs)
        raw = self._sock.makefile("rb", buffering=0)
        return io.BufferedReader(_DeadlineReader(raw, self._sock, self._deadline))


def _deadline_connection(base: Any, deadline: float) -> Any:
    class _Connection(base):
        def connect(self) -> None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("deadline passed")
            self.timeout = left
            super().connect()
            self.sock = _DeadlineSocket(self.sock, deadline)  # type: ignore[has-type]

    return _Connection


class _HTTPHandler(urllib.request.HTTPHandler):
    def __init__(self, deadline: float):
        super().__init__()
        self._conn = _deadline_connection(http.client.HTTPConnection, deadline)

    def http_open(self, req: Any) -> Any:
        return self.do_open(self._conn, req)


class _HTTPSHandler(urllib.request.HTTPSHandler):
    def __init__(self, deadline: float):
        super().__init__()
        self._conn = _deadline_connection(http.client.HTTPSConnection, deadline)

    def https_open(self, req: Any) -> Any:
        return self.do_open(self._conn, req, context=self._context)  # type: ignore[attr-defined]


class _RedirectHandler(urllib.request.HTTPRedirectHandler):
    """Follows redirects to http(s) URLs only (urllib alone would also follow ``ftp://``)."""

    def redirect_request(self, req: Any, fp: Any, code: int, msg: str, headers: Any, newurl: str) -> Any:
        scheme = urllib.parse.urlsplit(newurl).scheme.lower()
        if scheme not in ("http", "https"):
            fp.close()
            raise LLMError(
                f"{req.full_url} redirected (HTTP {code}) to a non-http(s) URL, refused: {newurl[:200]!r}"
            )
        return super().redirect_request(req, fp, code, msg, headers, newurl)


def _opener(deadline: float) -> urllib.request.OpenerDirector:
    """An opener whose connections end at ``deadline`` and whose redirects stay on http(s)."""
    return urllib.request.build_opener(_HTTPHandler(deadline), _HTTPSHandler(deadline), _RedirectHandler())
