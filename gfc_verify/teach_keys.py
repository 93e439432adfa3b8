"""The answer keys of the lecture exercises: salted, slow digests, never an answer in clear.

An exercise of :mod:`gfc_verify.teach` whose answer is one fixed number or
word is checked against its :data:`KEYS`: a salted PBKDF2 digest of the
answer rounded to :data:`KEY_DIGITS` significant digits (:func:`make_key`),
made from ``tests/teach_answers.py`` (the instructor's recomputation, not
shipped in the wheel; ``python -m tests.teach_answers`` prints the
:data:`KEYS` literal at the end of this module).  :func:`keyed` checks an
answer against them, accepting the equivalent forms of a number
(:func:`as_scalar`).
"""

from __future__ import annotations

import hashlib
import itertools
import math
import secrets
from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = ["KEYS", "KEY_DIGITS", "KEY_ITERATIONS", "Key", "KeyKind", "PartKind", "as_scalar",
           "keyed", "make_key"]


def as_scalar(answer) -> float | None:
    """The one real number ``answer`` stands for, or None if it is not one."""
    if isinstance(answer, bool | np.bool_ | str | bytes):
        return None
    try:
        a = np.asarray(answer)
    except Exception:  # noqa: BLE001 - an object NumPy cannot read is not a number
        return None
    if a.size != 1 or not (np.issubdtype(a.dtype, np.number)) or np.iscomplexobj(a):
        return None
    return float(a.reshape(()))


#: Significant digits a numeric key keeps: an answer within about one unit of
#: the 7th digit is accepted (every exercise's own tolerance is looser than a
#: float computation's error and tighter than a guess).
KEY_DIGITS = 7
#: PBKDF2 rounds per digest: a check costs a few milliseconds, while trying
#: every 7-digit value of a known magnitude costs hours.  A deterrent against
#: reading the key, not a secret: an integer or a word alone is a small space,
#: so an integer is keyed together with a number (a ``"tuple"`` key).
KEY_ITERATIONS = 20_000


KeyKind = Literal["number", "integer", "word", "tuple"]
PartKind = Literal["number", "integer"]


@dataclass(frozen=True, kw_only=True)
class Key:
    """A salted, slow digest of one exercise's answer, rounded (no answer in clear).

    ``exponent``: a number is rounded to a multiple of ``10**exponent``
    (:data:`KEY_DIGITS` significant digits); 0 for integers and words.
    ``parts``: for a ``"tuple"`` key, each entry's kind and exponent, in order
    (an integer and a number keyed together cost a blind search as much as
    the number alone: no entry can be found on its own).
    """

    kind: KeyKind
    exponent: int
    salt: str
    digest: str
    parts: tuple[tuple[PartKind, int], ...] = ()


def _digest(ex_id: str, token: str, salt: str) -> str:
    return hashlib.pbkdf2_hmac("sha256", f"{ex_id}|{token}".encode(), bytes.fromhex(salt),
                               KEY_ITERATIONS).hex()


def _exponent(value: float) -> int:
    return math.floor(math.log10(abs(value))) - (KEY_DIGITS - 1)


def make_key(ex_id: str, value, kind: KeyKind, parts: tuple[PartKind, ...] = ()) -> Key:
    """The key of answer ``value`` (the instructor's side: ``tests/teach_answers.py``).

    A ``"word"`` key may be made of a sequence of words, joined by commas in order;
    a ``"tuple"`` key is made of a sequence of numbers whose kinds ``parts`` names.
    """
    salt = secrets.token_hex(8)
    spec: tuple[tuple[PartKind, int], ...] = ()
    if kind == "number":
        exponent = _exponent(value)
        token = str(round(value / 10.0**exponent))
    elif kind == "integer":
        exponent, token = 0, str(int(value))
    elif kind == "tuple":
        if len(parts) != len(value):
            raise ValueError(f"{ex_id}: {len(value)} values for {len(parts)} parts")
        spec = tuple((k, _exponent(v) if k == "number" else 0) for k, v in zip(parts, value,
                                                                            strict=True))
        exponent = 0
        token = ";".join(str(round(v / 10.0**e)) if k == "number" else str(int(v))
                         for (k, e), v in zip(spec, value, strict=True))
    else:  # a word, or a sequence of words keyed together
        words = [value] if isinstance(value, str) else list(value)
        exponent, token = 0, ",".join(str(w).strip().lower() for w in words)
    return Key(kind=kind, exponent=exponent, salt=salt, digest=_digest(ex_id, token, salt),
               parts=spec)


def _scalar_tokens(kind: PartKind, exponent: int, answer) -> list[str] | None:
    """The tokens one number may round to (None: not a number of that kind)."""
    a = as_scalar(answer)
    if a is None or not math.isfinite(a):
        return None
    if kind == "integer":
        return [str(int(a))] if a == round(a) else None
    k = round(a / 10.0**exponent)
    return [str(k - 1), str(k), str(k + 1)]  # either side of a rounding boundary


def _tokens(key: Key, answer) -> list[str] | None:
    """The tokens ``answer`` may round to under ``key`` (None: not of the key's kind)."""
    if key.kind == "word":
        return [answer.strip().lower()] if isinstance(answer, str) else None
    if key.kind != "tuple":
        return _scalar_tokens(key.kind, key.exponent, answer)
    if isinstance(answer, str | bytes | dict | set | frozenset) or not hasattr(answer, "__len__"):
        return None  # a set has no order: it is not a tuple
    entries = list(np.ravel(answer)) if isinstance(answer, np.ndarray) else list(answer)
    if len(entries) != len(key.parts):
        return None
    each = [_scalar_tokens(k, e, x) for (k, e), x in zip(key.parts, entries, strict=True)]
    if any(t is None for t in each):
        return None
    return [";".join(combo) for combo in itertools.product(*each)]


def keyed(ex_id: str, answer, what: str, hint: str = "") -> str | None:
    """Compare ``answer`` with the keys of ``ex_id`` (any of them is right)."""
    for key in KEYS[ex_id]:
        tokens = _tokens(key, answer)
        if tokens is None:
            return f"expected {_form(key)} for {what}, got {answer!r}."
        if any(_digest(ex_id, t, key.salt) == key.digest for t in tokens):
            return None
    return f"{what} is not right.{' ' + hint if hint else ''}"


_FORMS = {"number": "a single real number", "integer": "an integer", "word": "a word"}


def _form(key: Key) -> str:
    """The form a key's answer takes, in words."""
    if key.kind == "tuple":
        return f"a tuple ({', '.join(_FORMS[k] for k, _ in key.parts)})"
    return _FORMS[key.kind]


#: exercise -> its keys (any one matches a right answer); made by
#: ``python -m tests.teach_answers``, checked by tests/test_teach.py
KEYS: dict[str, tuple[Key, ...]] = {
    "L0.1": (
        Key(kind="word", exponent=0, salt="451802b3495977de",
            digest="97febc92a8c6182d5fe0739a5297c50a278974934d45436ed97655a179173a60"),
    ),
    "L1.1": (
        Key(kind="tuple", exponent=0, salt="caace44a0615139d",
            digest="366085cbaa6658bd1520305dc8c60d83d95e0afe1a35635958ab52c22845823e",
            parts=(("integer", 0), ("number", -6))),
    ),
    "L1.3": (
        Key(kind="tuple", exponent=0, salt="d1303dffcb914343",
            digest="cd15f18ca89e12d96bc65de0dde20ec82dae80ff78ea03c809cd3c1ed6424b6a",
            parts=(("integer", 0), ("number", -5))),
    ),
    "L2.1": (
        Key(kind="number", exponent=-6, salt="5d265904d433d3f9",
            digest="17a051c851d5ccbee2e93bc679d276316e1a786d37c853c32005eaeb0d264cf6"),
    ),
    "L2.2": (
        Key(kind="number", exponent=-6, salt="c98de2b5bc7dce39",
            digest="9f0e65a3d11731490ba8941a61a67c15bc29b9274b900ff6a0e1cd65ca64651f"),
    ),
    "L3.2": (
        Key(kind="number", exponent=-5, salt="37e9433a4c3231e1",
            digest="2f9eba784cf5e1f9a025a0225a8a12dc30dfd9358118469fcc506b5a31f7db40"),
    ),
    "L4.1": (
        Key(kind="number", exponent=-6, salt="a8aceef2691994d6",
            digest="d1c1003f283ee97fb9fe5d664d22a229fbdca89a249dd9ccac2fa758fca8e7d9"),
    ),
    "L5.1": (
        Key(kind="number", exponent=-6, salt="d726dabdf69c508b",
            digest="c05407eb71e89d05539d739b930e86e6e6a0378e49bcd116f066edd12e221752"),
    ),
    "L8.1": (
        Key(kind="number", exponent=-9, salt="acb5d07aeb560d0a",
            digest="8a55b4e9ed03036ca1544ae65881800a6c0df9e5123a608b42495513a2d5e5af"),
    ),
    "L11.1": (
        Key(kind="number", exponent=-8, salt="594c9e08257fbaa7",
            digest="d79ca2c13166f02bd755b95fed4eccedb013199eee2cb674b64ca1ae1f6bb5dc"),
        Key(kind="number", exponent=-8, salt="0fabfadd2ef2683b",
            digest="12ccdb9f7d827c5bb3cd814a36fca19c784deb85ab97e53aa2d715079ebce28a"),
    ),
}
