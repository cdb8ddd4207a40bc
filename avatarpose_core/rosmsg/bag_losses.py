"""What a read of a bag lost: messages the bag says it holds but that could not be read or decoded.

rosbags skips a chunk whose records are garbled without a word, and a salvaged MCAP ends at its damage;
the message counts a bag records (the MCAP summary, metadata.yaml) show what went missing. A reader
counts per topic what it was given and what it could not decode; `BagLosses` turns that into numbers a
run can report (and an exit status can rest on).
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import yaml


def recorded_counts(metadata_yaml: Path) -> dict[str, int]:
    """Topic -> message count as recorded in a rosbag2 metadata.yaml; {} when it is missing or unreadable."""
    try:
        info = yaml.safe_load(metadata_yaml.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        return {t["topic_metadata"]["name"]: int(t["message_count"]) for t in info["topics_with_message_count"]}
    except Exception:  # a damaged metadata.yaml: its counts are simply not known
        return {}


class BagLosses:
    """Per topic: messages recorded but missing from the storage (`unreadable`) and records that did not decode."""

    def __init__(self) -> None:
        self.unreadable: Counter[str] = Counter()   # topic -> messages recorded but never delivered
        self.undecodable: Counter[str] = Counter()  # topic -> delivered records that did not deserialise
        self.first_error: dict[str, str] = {}       # topic -> why its first undecodable message failed
        self.recorded: dict[str, int] = {}          # topic -> count the bag recorded, where known

    def note_pass(self, expected: dict[str, int], seen: Counter[str], undecodable: Counter[str]) -> None:
        """One pass over topics: `seen` records delivered (decodable or not) against `expected` recorded.
        Passes over the same topics do not add up: the largest loss of any pass is kept."""
        for topic, count in expected.items():
            self.recorded.setdefault(topic, count)
            self.unreadable[topic] = max(self.unreadable[topic], count - seen[topic])
            self.undecodable[topic] = max(self.undecodable[topic], undecodable[topic])
        self.unreadable, self.undecodable = +self.unreadable, +self.undecodable  # drop the zeros

    def note_salvage(self, recorded: dict[str, int], recovered: dict[str, int]) -> None:
        """A salvaged file: what metadata.yaml recorded against what the intact part held."""
        for topic, count in recorded.items():
            self.recorded[topic] = count
            if count > recovered.get(topic, 0):
                self.unreadable[topic] = max(self.unreadable[topic], count - recovered.get(topic, 0))

    @property
    def by_topic(self) -> dict[str, int]:
        """Topic -> messages lost (unreadable + undecodable), only topics that lost some."""
        return dict(sorted((self.unreadable + self.undecodable).items()))

    @property
    def total(self) -> int:
        return sum(self.by_topic.values())

    def describe(self) -> list[str]:
        """One line per kind of loss, naming its topics: "/cam0/image_raw, /cam0/mask: 5 of 12 messages unreadable"."""
        by_text: dict[str, list[str]] = {}
        for topic in sorted(set(self.unreadable) | set(self.undecodable)):
            of = f" of {self.recorded[topic]}" if topic in self.recorded else ""
            parts = []
            if self.unreadable[topic]:
                parts.append(f"{self.unreadable[topic]}{of} messages unreadable (damaged storage)")
            if self.undecodable[topic]:
                parts.append(f"{self.undecodable[topic]}{of} messages undecodable ({self.first_error[topic]})")
            by_text.setdefault("; ".join(parts), []).append(topic)
        return [f"{', '.join(topics)}: {text}" for text, topics in by_text.items()]
