"""A small word-level tokenizer for the tiny preset, built offline (the PaliGemma tokenizer is a gated
hub download).

π0.5's processor writes prompts "Task: <instruction>, State: <16 bin indices 0–255>;\\nAction: ".
The vocabulary is the special tokens, the 256 state bins, the prompt words and punctuation, and the
words of every fwbc task instruction; anything else maps to [UNK]. Text is lower-cased and split on
whitespace and punctuation. The tokenizer is deterministic (same vocabulary on every machine), so a
tiny checkpoint needs only the config to rebuild it.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

SPECIALS = ["<pad>", "<unk>", "<bos>", "<eos>"]
PROMPT_WORDS = ["task", "state", "action", ",", ";", ":", ".", "kg"]
INSTRUCTIONS = [
    "open the door and drive through it",
    "pick up the bottle and place it on the marked spot",
    "pick up the eraser, wipe the stains off the whiteboard, and put the eraser back",
    "move the arm freely",
    "hold the payload",
    "touch the wall briefly",
]
EXTRA_WORDS = (
    "a an to of in with at from into onto left right forward back push pull close grasp release drawer handle".split()
)


def vocabulary() -> list[str]:
    words: list[str] = []
    for text in INSTRUCTIONS:
        words += re.findall(r"\w+|[^\w\s]", text.lower())
    ordered = SPECIALS + [str(i) for i in range(256)] + PROMPT_WORDS + EXTRA_WORDS
    for w in words:
        if w not in ordered:
            ordered.append(w)
    return list(dict.fromkeys(ordered))


@lru_cache(maxsize=1)
def tiny_tokenizer():
    """A `transformers.PreTrainedTokenizerFast` over `vocabulary()` (vocab size < 512)."""
    from tokenizers import Regex, Tokenizer, normalizers, pre_tokenizers
    from tokenizers.models import WordLevel
    from transformers import PreTrainedTokenizerFast

    vocab = {w: i for i, w in enumerate(vocabulary())}
    tok = Tokenizer(WordLevel(vocab, unk_token="<unk>"))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.WhitespaceSplit(), pre_tokenizers.Split(Regex(r"\w+|[^\w\s]"), behavior="isolated")]
    )
    fast = PreTrainedTokenizerFast(
        tokenizer_object=tok, pad_token="<pad>", unk_token="<unk>", bos_token="<bos>", eos_token="<eos>"
    )
    return fast


def resolve_tokenizer(name: str):
    """A tokenizer object for `PI05ForceConfig.tokenizer_name`: the bundled tiny one, a local folder,
    or a hub name (e.g. google/paligemma-3b-pt-224, which needs hub access or a local cache)."""
    from fwbc.policy.configuration_pi05_force import TINY_TOKENIZER

    if name == TINY_TOKENIZER:
        return tiny_tokenizer()
    from transformers import AutoTokenizer

    if Path(name).exists():
        return AutoTokenizer.from_pretrained(name, local_files_only=True)
    return AutoTokenizer.from_pretrained(name)
