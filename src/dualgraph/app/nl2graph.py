"""``nl2graph`` subcommand: text to validated task-graph JSON (offline parser, or an LLM with --base-url)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from dualgraph.app.errors import CLIError
from dualgraph.language.llm import DEFAULT_API_KEY_ENV


def add_nl2graph_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``nl2graph TEXT [--base-url URL --model NAME --api-key-env VAR --timeout S --retries N]``.

    ``subparsers`` is the object returned by ``ArgumentParser.add_subparsers``. The command's ``func(args)``
    returns the task-graph dict (the main CLI prints it as JSON). Without ``--base-url`` the offline
    controlled-phrasing parser is used. ``TEXT`` = ``-`` reads the text from stdin.
    """
    p = subparsers.add_parser(
        "nl2graph",
        help="turn a mission description into task-graph JSON",
        description=__doc__,
    )
    p.add_argument("text", help="the mission description ('-' reads stdin)")
    p.add_argument(
        "--base-url", default=None, help="OpenAI-compatible API base URL, e.g. http://127.0.0.1:8000/v1"
    )
    p.add_argument("--model", default="qwen-vl-plus", help="model name (with --base-url)")
    p.add_argument(
        "--api-key-env", default=DEFAULT_API_KEY_ENV, help="environment variable holding the API key"
    )
    p.add_argument("--timeout", type=float, default=30.0, help="seconds per request")
    p.add_argument("--retries", type=int, default=2, help="retries after an invalid model reply")
    p.set_defaults(func=run_nl2graph)
    return p


def run_nl2graph(args: argparse.Namespace) -> dict[str, Any]:
    """The command: returns the validated task graph as a dict (defaults filled in)."""
    from dualgraph.language import LLMClient, LLMError, text_to_graph

    text = sys.stdin.read() if args.text == "-" else args.text
    client = None
    if args.base_url is not None:
        try:
            client = LLMClient(
                base_url=args.base_url,
                model=args.model,
                api_key_env=args.api_key_env,
                timeout=args.timeout,
                max_retries=args.retries,
            )
        except ValueError as e:
            raise _cli_error(str(e)) from None
    try:
        graph = text_to_graph(text, client)
    except LLMError as e:
        raise _cli_error(f"nl2graph: {e}") from None
    return graph.to_dict()


def _cli_error(message: str) -> Exception:
    return CLIError(message)
