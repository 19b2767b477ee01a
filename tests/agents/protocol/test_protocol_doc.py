from __future__ import annotations

from pathlib import Path

from agents.protocol.keys import KEYS
from agents.protocol.messages import MESSAGE_TYPES

DOC = Path(__file__).resolve().parents[3] / "docs" / "protocol.md"


def test_protocol_doc_lists_every_key_and_message() -> None:
    text = DOC.read_text(encoding="utf-8")
    missing = [s.pattern for s in KEYS.values()
               if f"`{s.pattern.replace('{vid}', '<vid>')}`" not in text]  # fmt: skip
    missing += [c.__name__ for c in MESSAGE_TYPES if f"| {c.__name__} |" not in text]
    assert missing == []
