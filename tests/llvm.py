"""The one marker for tests that need Mitsuba's llvm variant (the scalar one takes
minutes where these take seconds). No skip reason for it is allowlisted
(tests/skips.toml), so a run that lacks the variant fails rather than goes green."""

from __future__ import annotations

import pytest
from crossrender.references.mitsuba import select_variant

LLVM = select_variant().variant == "llvm_ad_rgb"
needs_llvm = pytest.mark.skipif(not LLVM, reason="needs Mitsuba's llvm variant")
