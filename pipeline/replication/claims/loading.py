"""Reading and checking ``data/thesis/claims.toml``: each claim's fields, its id against
its chapter, and its test against the registry (:data:`TESTS`)."""
from __future__ import annotations

from pipeline.errors import DataError
from pipeline.io.values import read_toml
from pipeline.replication.claims.registry import (CLAIMS_FILE, CONCLUSIONS, ID_PATTERN, TESTS,
                                                  Claim)

__all__ = ["CLAIM_KEYS", "load_claims"]

CLAIM_KEYS = ("id", "chapter", "location", "quote", "claim", "test", "untestable")


def load_claims(path=CLAIMS_FILE):
    """Read and check ``claims.toml``; a problem is a one-line :class:`DataError` naming
    the file and the key (``claims[3].test``).

    Parameters
    ----------
    path : str or Path
        Default :data:`~pipeline.replication.claims.registry.CLAIMS_FILE`.

    Returns
    -------
    list of Claim
        In the file's order.
    """
    doc = read_toml(path)
    unknown = sorted(set(doc) - {"schema", "claims"})
    if unknown:
        raise DataError(path, unknown[0], "unknown key (expected schema, claims)")
    if doc.get("schema", 1) != 1:
        raise DataError(path, "schema", f"schema {doc['schema']!r} is not 1")
    items = doc.get("claims")
    if not isinstance(items, list) or not items:
        raise DataError(path, "claims", "missing or not a list of claims ([[claims]])")
    claims, seen = [], set()
    for i, item in enumerate(items):
        claims.append(_claim(path, f"claims[{i}]", item, seen))
    return claims


def _claim(path, key, item, seen):
    """One checked claim; ``seen`` holds the ids read so far."""
    _check_fields(path, key, item)
    cid, chapter = item["id"], item["chapter"]
    _check_id(path, key, cid, chapter, seen)
    for field in ("location", "quote", "claim"):
        if not item[field].strip():
            raise DataError(path, f"{key}.{field}", f"empty (claim {cid})")
    test, untestable = item["test"], item.get("untestable", "")
    _check_test(path, key, cid, chapter, test, untestable)
    return Claim(cid, str(chapter), item["location"], item["quote"], item["claim"], test,
                 untestable)


def _check_fields(path, key, item):
    """A table of the known keys, each present (``untestable`` may be left out) and a
    string (``chapter`` may be a number)."""
    if not isinstance(item, dict):
        raise DataError(path, key, "not a table")
    for field in item:
        if field not in CLAIM_KEYS:
            raise DataError(path, f"{key}.{field}", "unknown key (expected "
                            + ", ".join(CLAIM_KEYS) + ")")
    for field in CLAIM_KEYS:
        if field == "untestable" and field not in item:
            continue
        if field not in item:
            raise DataError(path, f"{key}.{field}", "missing")
        if field != "chapter" and not isinstance(item[field], str):
            raise DataError(path, f"{key}.{field}", "not a string")


def _check_id(path, key, cid, chapter, seen):
    """An id ``C<chapter>.<n>``, new, and of the claim's chapter (the conclusions are 8)."""
    m = ID_PATTERN.fullmatch(cid)
    if not m:
        raise DataError(path, f"{key}.id", f"{cid!r} is not of the form C<chapter 4-8>.<n>")
    if cid in seen:
        raise DataError(path, f"{key}.id", f"duplicate id {cid!r}")
    seen.add(cid)
    if chapter == CONCLUSIONS:
        expected = "8"
    elif isinstance(chapter, int) and not isinstance(chapter, bool) and 4 <= chapter <= 7:
        expected = str(chapter)
    else:
        raise DataError(path, f"{key}.chapter",
                        f"{chapter!r} is not 4, 5, 6, 7 or 'conclusions' (claim {cid})")
    if m.group(1) != expected:
        raise DataError(path, f"{key}.id", f"{cid!r} does not match its chapter {chapter!r}")


def _check_test(path, key, cid, chapter, test, untestable):
    """A registered test of the claim's scope and no ``untestable``; or no test and a
    reason in ``untestable``."""
    if test:
        scope = CONCLUSIONS if chapter == CONCLUSIONS else f"chapter{chapter}"
        if test not in TESTS:
            raise DataError(path, f"{key}.test",
                            f"{test!r} is not a test of pipeline.replication.claims (claim {cid})")
        if TESTS[test][0] != scope:
            raise DataError(path, f"{key}.test", f"{test!r} tests {TESTS[test][0]}, not "
                            f"{scope} (claim {cid})")
        if untestable:
            raise DataError(path, f"{key}.untestable",
                            f"given although the claim names a test (claim {cid})")
    elif not isinstance(untestable, str) or not untestable.strip():
        raise DataError(path, f"{key}.untestable",
                        f"test is empty: say why the claim cannot be tested (claim {cid})")
