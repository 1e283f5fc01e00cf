"""Episode seeds of an evaluation campaign.

An episode's seed depends only on ``(campaign seed, family, index)`` (docs/evaluation.md):
never on the configuration, the number of workers or the order episodes finish in, so every
configuration of a campaign meets the same starts and any episode can be re-run alone with
``mppidock run --seed <episode seed>``.
"""

from __future__ import annotations

import numpy as np

from mppidock.sim.seeding import check_seed

# Fixed codes, one per family; never renumber (that would change every campaign's starts).
FAMILY_CODES = {"front": 1, "side": 2, "behind": 3, "harbour": 4, "mission": 5}


def episode_seed(campaign_seed: int, family: str, index: int) -> int:
    """Seed of episode ``index`` of ``family`` in the campaign seeded ``campaign_seed``.

    ``SeedSequence([campaign_seed, FAMILY_CODES[family], index]).generate_state(1)[0]``:
    an integer in ``[0, 2**32)``.

    Raises
    ------
    ValueError
        Negative or non-integer seed or index, unknown family.
    """
    campaign_seed = check_seed(campaign_seed)
    if family not in FAMILY_CODES:
        raise ValueError(f"unknown family {family!r}; expected one of {list(FAMILY_CODES)}")
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
        raise ValueError(f"episode index must be a non-negative integer, got {index!r}")
    seq = np.random.SeedSequence([campaign_seed, FAMILY_CODES[family], int(index)])
    return int(seq.generate_state(1, dtype=np.uint32)[0])
