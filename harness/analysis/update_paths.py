"""The update paths' learning comparison: its reading lives in :mod:`harness.analysis.readings.update_paths`; this name
stays because the pinned pre-registration (:mod:`harness.update_paths`) cites it."""

from .readings.update_paths import NAME, complete, markdown, reading_section, reading_table, write_reading

__all__ = ["NAME", "complete", "markdown", "reading_section", "reading_table", "write_reading"]
