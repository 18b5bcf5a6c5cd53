"""Natural language to task graph (paper Sec. IV-B): schema, offline parser, LLM client, scenario adapter.

Imports only the standard library and the physical model (no torch, no gymnasium).
"""

from __future__ import annotations

from dualgraph.language.adapter import build_scenario, to_scenario_tasks
from dualgraph.language.llm import LLMClient, LLMError
from dualgraph.language.parser import parse_text
from dualgraph.language.schema import DEFAULTS, TASK_GRAPH_JSON_SCHEMA, NamedTask, TaskGraph

__all__ = [
    "DEFAULTS",
    "TASK_GRAPH_JSON_SCHEMA",
    "LLMClient",
    "LLMError",
    "NamedTask",
    "TaskGraph",
    "build_scenario",
    "parse_text",
    "text_to_graph",
    "to_scenario_tasks",
]


def text_to_graph(text: str, client: LLMClient | None = None) -> TaskGraph:
    """The task graph of ``text``: with the offline controlled-phrasing parser when ``client`` is None,
    else with the language model behind ``client``."""
    return parse_text(text) if client is None else client.text_to_graph(text)
