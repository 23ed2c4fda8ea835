"""The printed entries the search reads: a chapter's printed-value file, and the entries
the thesis prints twice (:class:`SameQuantity`, :data:`THESIS_SAME_QUANTITY`) — second,
independent prints of one number.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import DataError

__all__ = ["SameQuantity", "THESIS_SAME_QUANTITY", "load_printed", "chapter_same_quantity"]


@dataclass(frozen=True)
class SameQuantity:
    """Two printed entries the text says are the same quantity (same shape, same units).

    Attributes
    ----------
    id : str
        An entry of the searched chapter.
    other_id : str
        The other entry (in another chapter: e.g. ``"chapter6:T6.7/deltaE/normal"``).
    evidence : str
        Where the text says so.
    other_entry : dict, optional
        The other printed entry when it is not among the searched chapter's entries.
    """

    id: str
    other_id: str
    evidence: str
    other_entry: dict | None = None


def load_printed(path):
    """Every entry with an ``id`` in a printed-value TOML file.

    Parameters
    ----------
    path : str or Path
        A printed-value file (``data/thesis/<chapter>.toml``).

    Returns
    -------
    dict
        ``{id: entry}`` in file order (the order neighbours are taken in); a repeated id
        is a :class:`~pipeline.errors.DataError`.
    """
    from pipeline.io.values import read_toml  # lazy: model pulls in the control stack
    out = {}
    for section, value in read_toml(path).items():
        if isinstance(value, list):
            for entry in value:
                if isinstance(entry, dict) and "id" in entry:
                    if entry["id"] in out:
                        raise DataError(path, f"{section}.{entry['id']}", "duplicate id")
                    out[entry["id"]] = entry
    return out


def _grid(entry, key="printed"):
    """The printed strings of an entry as a list of rows (a scalar is 1 x 1, a vector 1 x n)."""
    value = entry[key]
    if isinstance(value, str):
        return [[value]]
    if all(isinstance(v, str) for v in value):
        return [list(value)]
    return [list(r) for r in value]


# Entries the thesis prints twice, with the place the printed-value files record it
# (data/thesis/chapterN.toml). Ids of another chapter are "chapterM:<id>".
THESIS_SAME_QUANTITY = (
    ("chapter4", "4.5/Kbeta", "chapter4:4.6/K1", "chapter4.toml notes.kbeta_vs_K1: both are "
     "the LQR gain of the MIMO model [B_PSS B_UPFC] with Q and R identity"),
    ("chapter5", "5.2/KmB", "chapter6:T6.4/mB/normal", "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter5", "5.2/KdeltaB", "chapter6:T6.5/deltaB/normal",
     "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter5", "5.2/KmE", "chapter6:T6.6/mE/normal", "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter5", "5.2/KdeltaE", "chapter6:T6.7/deltaE/normal",
     "chapter5.toml notes.gains_vs_chapter6"),
    ("chapter7", "7.2/bryson/light", "chapter6:T6.5/deltaB/light",
     "chapter7.toml header: the Bryson gains are printed with the same strings as Table 6.5"),
    ("chapter7", "7.2/bryson/normal", "chapter6:T6.5/deltaB/normal",
     "chapter7.toml header: the Bryson gains are printed with the same strings as Table 6.5"),
    ("chapter7", "7.2/bryson/heavy", "chapter6:T6.5/deltaB/heavy",
     "chapter7.toml header: the Bryson gains are printed with the same strings as Table 6.5"),
)


def chapter_same_quantity(chapter, root):
    """The :class:`SameQuantity` pairs of one chapter (either side), from
    :data:`THESIS_SAME_QUANTITY`, with entries of other chapters read from their files.

    Parameters
    ----------
    chapter : str
        ``"chapter4"`` … ``"chapter7"``.
    root : str or Path
        The repository root (``data/thesis/<chapter>.toml``).

    Returns
    -------
    list of SameQuantity
        One per pair; the other side's entry is attached when it is in another chapter.
    """
    root = Path(root)
    cache = {}

    def entry(ref):
        ch, eid = ref.split(":", 1)
        if ch not in cache:
            cache[ch] = load_printed(root / "data/thesis" / f"{ch}.toml")
        if eid not in cache[ch]:
            raise DataError(root / "data/thesis" / f"{ch}.toml", eid, "entry not found")
        return cache[ch][eid]

    out = []
    for ch, eid, other, evidence in THESIS_SAME_QUANTITY:
        pairs = [(f"{ch}:{eid}", other), (other, f"{ch}:{eid}")]
        for mine, theirs in pairs:
            mch, mid = mine.split(":", 1)
            if mch != chapter:
                continue
            tch, tid = theirs.split(":", 1)
            if tch == chapter:
                out.append(SameQuantity(mid, tid, evidence))
            else:
                out.append(SameQuantity(mid, theirs, evidence, entry(theirs)))
    unique = {}                     # a pair inside one chapter comes twice: keep one
    for sq in out:
        unique.setdefault(frozenset((sq.id, sq.other_id)), sq)
    return list(unique.values())
