"""Token secrets and digests."""

from __future__ import annotations

from backend.core.security import Role, digests_equal, hash_token, new_token


def test_tokens_are_random_and_prefixed() -> None:
    tokens = {new_token() for _ in range(50)}
    assert len(tokens) == 50
    assert all(t.startswith("skp_") and len(t) == 4 + 43 for t in tokens)


def test_hash_is_sha256_hex() -> None:
    assert hash_token("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    assert digests_equal(hash_token("x"), hash_token("x"))
    assert not digests_equal(hash_token("x"), hash_token("y"))


def test_roles() -> None:
    assert Role.operator.allows(Role.viewer) and Role.operator.allows(Role.operator)
    assert Role.viewer.allows(Role.viewer) and not Role.viewer.allows(Role.operator)
