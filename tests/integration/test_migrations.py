"""Migrations go up, down and up again on an empty database."""

from __future__ import annotations

import pytest
from sqlalchemy import create_engine, inspect, text

from simt.commands.platform import migrate

pytestmark = pytest.mark.integration

TABLES = {
    "sites",
    "cameras",
    "calibrations",
    "scanlines",
    "video_sources",
    "jobs",
    "tracks",
    "track_points",
    "road_segments",
    "segment_risk",
}


def _state(url: str) -> tuple[set[str], bool]:
    engine = create_engine(url)
    try:
        with engine.connect() as c:
            tables = set(inspect(c).get_table_names())
            postgis = bool(
                c.execute(
                    text("SELECT count(*) FROM pg_extension WHERE extname='postgis'")
                ).scalar()
            )
        return tables, postgis
    finally:
        engine.dispose()


def test_upgrade_downgrade_upgrade_on_empty_database(postgres):
    url = postgres.create_database("simt_migrations")
    assert _state(url) == (set(), False)

    migrate(url)
    tables, postgis = _state(url)
    assert TABLES <= tables and postgis

    migrate(url, "base", down=True)
    tables, postgis = _state(url)
    assert not (TABLES & tables)
    assert not postgis

    migrate(url)
    tables, postgis = _state(url)
    assert TABLES <= tables and postgis


def test_track_points_indexed_for_bbox_and_time(postgres):
    url = postgres.create_database("simt_indexes")
    migrate(url)
    engine = create_engine(url)
    with engine.connect() as c:
        idx = {
            r[0]: r[1]
            for r in c.execute(
                text("SELECT indexname, indexdef FROM pg_indexes WHERE tablename='track_points'")
            )
        }
    engine.dispose()
    assert any("gist" in d and "(geom)" in d for d in idx.values()), idx
    assert any("(job_id, t)" in d for d in idx.values()), idx
