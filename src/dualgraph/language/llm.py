"""Text to task graph with an OpenAI-compatible chat-completions endpoint (paper Sec. IV-B), stdlib only.

The model's reply is untrusted data: it is parsed with :func:`json.loads` and validated by
:meth:`TaskGraph.from_dict`, never executed. An invalid reply (not JSON, or failing validation) is answered
with a user message holding the error, up to ``max_retries`` times. Transport problems (timeout, HTTP error,
unreachable server, malformed response envelope) raise :class:`LLMError` at once, without retries.

The API key is read from the environment variable ``api_key_env`` (default ``DUALGRAPH_LLM_API_KEY``) when a
request is sent; if it is unset or empty no ``Authorization`` header is sent (local servers).
"""

from __future__ import annotations

import http.client
import json
import os
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass

from dualgraph.language.schema import TASK_GRAPH_JSON_SCHEMA, TaskGraph
from dualgraph.physics.errors import ValidationError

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
        timeout: seconds per HTTP request.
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
        scheme = urllib.parse.urlparse(self.base_url).scheme
        if scheme not in ("http", "https"):
            raise ValueError(f"base_url: must be an http(s) URL, got {self.base_url!r}")
        if not self.timeout > 0:
            raise ValueError(f"timeout: must be > 0, got {self.timeout!r}")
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
        key = os.environ.get(self.api_key_env, "")
        if key:
            headers["Authorization"] = f"Bearer {key}"
        req = urllib.request.Request(self.url, data=json.dumps(body).encode(), headers=headers, method="POST")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as resp:  # noqa: S310 (scheme checked)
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

    def text_to_graph(self, text: str) -> TaskGraph:
        """Ask the model for the task graph of ``text``; validate it, feeding errors back on failure."""
        messages = [{"role": "system", "content": self.system_prompt()}, {"role": "user", "content": text}]
        error = ""
        for _ in range(1 + self.max_retries):
            reply = self.chat(messages)
            try:
                return TaskGraph.from_dict(json.loads(_strip_fence(reply)))
            except json.JSONDecodeError as e:
                error = f"not valid JSON ({e.msg} at line {e.lineno} column {e.colno})"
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
