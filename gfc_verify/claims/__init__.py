"""Claim checkers: verdict types and one module per theorem."""

from gfc_verify.claims.theorem1 import CLAIMS, check_theorem1
from gfc_verify.claims.verdict import VERDICTS, ClaimResult, classify, summarise

__all__ = ["CLAIMS", "VERDICTS", "ClaimResult", "check_theorem1", "classify", "summarise"]
