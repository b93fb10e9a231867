"""Initial schema: PostGIS extension, sites, cameras, calibrations, scanlines, videos, jobs,
tracks, track points, road segments and segment risk.

Revision ID: 0001
Revises:
Create Date: 2026-12-13 08:45:17.958034
"""

from __future__ import annotations

from collections.abc import Sequence

import geoalchemy2
import sqlalchemy as sa
from alembic import op
from geoalchemy2 import Geometry
from sqlalchemy.dialects import postgresql

revision: str = '0001'
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.execute("CREATE EXTENSION IF NOT EXISTS postgis")
    op.create_geospatial_table('sites',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('name', sa.String(length=200), nullable=False),
    sa.Column('crs', sa.String(length=64), nullable=True),
    sa.Column('geom', Geometry(geometry_type='POINT', srid=4326, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry'), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), server_default=sa.text('now()'), nullable=False),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_sites')),
    sa.UniqueConstraint('name', name=op.f('uq_sites_name'))
    )
    op.create_geospatial_index('idx_sites_geom', 'sites', ['geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_table('cameras',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('site_id', sa.UUID(), nullable=False),
    sa.Column('name', sa.String(length=200), nullable=False),
    sa.Column('kind', sa.String(length=16), nullable=False),
    sa.Column('image_width', sa.Integer(), nullable=True),
    sa.Column('image_height', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), server_default=sa.text('now()'), nullable=False),
    sa.ForeignKeyConstraint(['site_id'], ['sites.id'], name=op.f('fk_cameras_site_id_sites'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_cameras')),
    sa.UniqueConstraint('site_id', 'name', name=op.f('uq_cameras_site_id'))
    )
    op.create_index(op.f('ix_cameras_site_id'), 'cameras', ['site_id'], unique=False)
    op.create_geospatial_table('road_segments',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('site_id', sa.UUID(), nullable=False),
    sa.Column('name', sa.String(length=200), nullable=False),
    sa.Column('geom', Geometry(geometry_type='POLYGON', srid=4326, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry', nullable=False), nullable=False),
    sa.ForeignKeyConstraint(['site_id'], ['sites.id'], name=op.f('fk_road_segments_site_id_sites'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_road_segments')),
    sa.UniqueConstraint('site_id', 'name', name=op.f('uq_road_segments_site_id'))
    )
    op.create_geospatial_index('idx_road_segments_geom', 'road_segments', ['geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_index(op.f('ix_road_segments_site_id'), 'road_segments', ['site_id'], unique=False)
    op.create_geospatial_table('calibrations',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('camera_id', sa.UUID(), nullable=False),
    sa.Column('crs', sa.String(length=64), nullable=True),
    sa.Column('params', postgresql.JSONB(astext_type=sa.Text()), nullable=False),
    sa.Column('mean_reprojection_px', sa.Float(), nullable=True),
    sa.Column('camera_geom', Geometry(geometry_type='POINTZ', srid=4326, dimension=3, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry'), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), server_default=sa.text('now()'), nullable=False),
    sa.ForeignKeyConstraint(['camera_id'], ['cameras.id'], name=op.f('fk_calibrations_camera_id_cameras'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_calibrations'))
    )
    op.create_geospatial_index('idx_calibrations_camera_geom', 'calibrations', ['camera_geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_index(op.f('ix_calibrations_camera_id'), 'calibrations', ['camera_id'], unique=False)
    op.create_geospatial_table('scanlines',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('camera_id', sa.UUID(), nullable=False),
    sa.Column('name', sa.String(length=100), nullable=False),
    sa.Column('movement', sa.String(length=200), nullable=True),
    sa.Column('pixel_geom', Geometry(geometry_type='LINESTRING', srid=0, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry', nullable=False), nullable=False),
    sa.Column('world_geom', Geometry(geometry_type='LINESTRING', srid=4326, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry'), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), server_default=sa.text('now()'), nullable=False),
    sa.ForeignKeyConstraint(['camera_id'], ['cameras.id'], name=op.f('fk_scanlines_camera_id_cameras'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_scanlines')),
    sa.UniqueConstraint('camera_id', 'name', name=op.f('uq_scanlines_camera_id'))
    )
    op.create_geospatial_index('idx_scanlines_pixel_geom', 'scanlines', ['pixel_geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_geospatial_index('idx_scanlines_world_geom', 'scanlines', ['world_geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_index(op.f('ix_scanlines_camera_id'), 'scanlines', ['camera_id'], unique=False)
    op.create_table('video_sources',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('camera_id', sa.UUID(), nullable=False),
    sa.Column('filename', sa.String(length=500), nullable=False),
    sa.Column('storage_key', sa.Text(), nullable=True),
    sa.Column('size_bytes', sa.BigInteger(), nullable=False),
    sa.Column('sha256', sa.String(length=64), nullable=False),
    sa.Column('fps', sa.Float(), nullable=True),
    sa.Column('frames', sa.Integer(), nullable=True),
    sa.Column('width', sa.Integer(), nullable=True),
    sa.Column('height', sa.Integer(), nullable=True),
    sa.Column('purged_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), server_default=sa.text('now()'), nullable=False),
    sa.ForeignKeyConstraint(['camera_id'], ['cameras.id'], name=op.f('fk_video_sources_camera_id_cameras'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_video_sources'))
    )
    op.create_index(op.f('ix_video_sources_camera_id'), 'video_sources', ['camera_id'], unique=False)
    op.create_table('jobs',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('video_id', sa.UUID(), nullable=False),
    sa.Column('site_id', sa.UUID(), nullable=False),
    sa.Column('camera_id', sa.UUID(), nullable=False),
    sa.Column('calibration_id', sa.UUID(), nullable=True),
    sa.Column('state', sa.Enum('queued', 'running', 'succeeded', 'failed', name='job_state'), nullable=False),
    sa.Column('stage', sa.String(length=32), nullable=True),
    sa.Column('progress', sa.Float(), nullable=False),
    sa.Column('error', sa.Text(), nullable=True),
    sa.Column('attempts', sa.Integer(), nullable=False),
    sa.Column('lease', sa.UUID(), nullable=True),
    sa.Column('celery_task_id', sa.String(length=64), nullable=True),
    sa.Column('params', postgresql.JSONB(astext_type=sa.Text()), nullable=False),
    sa.Column('summary', postgresql.JSONB(astext_type=sa.Text()), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), server_default=sa.text('now()'), nullable=False),
    sa.Column('started_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('heartbeat_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
    sa.ForeignKeyConstraint(['calibration_id'], ['calibrations.id'], name=op.f('fk_jobs_calibration_id_calibrations'), ondelete='SET NULL'),
    sa.ForeignKeyConstraint(['camera_id'], ['cameras.id'], name=op.f('fk_jobs_camera_id_cameras'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['site_id'], ['sites.id'], name=op.f('fk_jobs_site_id_sites'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['video_id'], ['video_sources.id'], name=op.f('fk_jobs_video_id_video_sources'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_jobs'))
    )
    op.create_index(op.f('ix_jobs_site_id'), 'jobs', ['site_id'], unique=False)
    op.create_index(op.f('ix_jobs_state'), 'jobs', ['state'], unique=False)
    op.create_index(op.f('ix_jobs_video_id'), 'jobs', ['video_id'], unique=False)
    op.create_table('segment_risk',
    sa.Column('id', sa.BigInteger(), autoincrement=True, nullable=False),
    sa.Column('segment_id', sa.UUID(), nullable=False),
    sa.Column('job_id', sa.UUID(), nullable=False),
    sa.Column('t_s', sa.Integer(), nullable=False),
    sa.Column('risk', sa.Float(), nullable=False),
    sa.Column('level', sa.SmallInteger(), nullable=False),
    sa.ForeignKeyConstraint(['job_id'], ['jobs.id'], name=op.f('fk_segment_risk_job_id_jobs'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['segment_id'], ['road_segments.id'], name=op.f('fk_segment_risk_segment_id_road_segments'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_segment_risk')),
    sa.UniqueConstraint('segment_id', 'job_id', 't_s', name=op.f('uq_segment_risk_segment_id'))
    )
    op.create_index(op.f('ix_segment_risk_job_id'), 'segment_risk', ['job_id'], unique=False)
    op.create_geospatial_table('tracks',
    sa.Column('id', sa.UUID(), nullable=False),
    sa.Column('job_id', sa.UUID(), nullable=False),
    sa.Column('scanline_id', sa.UUID(), nullable=True),
    sa.Column('scanline_name', sa.String(length=100), nullable=False),
    sa.Column('movement', sa.String(length=200), nullable=True),
    sa.Column('t_start', sa.Float(), nullable=False),
    sa.Column('t_end', sa.Float(), nullable=False),
    sa.Column('n_points', sa.Integer(), nullable=False),
    sa.Column('mean_speed_mps', sa.Float(), nullable=True),
    sa.Column('geom', Geometry(geometry_type='LINESTRING', srid=4326, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry'), nullable=True),
    sa.Column('pixel_geom', Geometry(geometry_type='LINESTRING', srid=0, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry', nullable=False), nullable=False),
    sa.ForeignKeyConstraint(['job_id'], ['jobs.id'], name=op.f('fk_tracks_job_id_jobs'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['scanline_id'], ['scanlines.id'], name=op.f('fk_tracks_scanline_id_scanlines'), ondelete='SET NULL'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_tracks'))
    )
    op.create_geospatial_index('idx_tracks_geom', 'tracks', ['geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_geospatial_index('idx_tracks_pixel_geom', 'tracks', ['pixel_geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_index(op.f('ix_tracks_job_id'), 'tracks', ['job_id'], unique=False)
    op.create_geospatial_table('track_points',
    sa.Column('id', sa.BigInteger(), autoincrement=True, nullable=False),
    sa.Column('track_id', sa.UUID(), nullable=False),
    sa.Column('job_id', sa.UUID(), nullable=False),
    sa.Column('frame', sa.Integer(), nullable=False),
    sa.Column('t', sa.Float(), nullable=False),
    sa.Column('s_px', sa.Float(), nullable=False),
    sa.Column('u', sa.Float(), nullable=False),
    sa.Column('v', sa.Float(), nullable=False),
    sa.Column('geom', Geometry(geometry_type='POINT', srid=4326, dimension=2, spatial_index=False, from_text='ST_GeomFromEWKT', name='geometry'), nullable=True),
    sa.Column('speed_mps', sa.Float(), nullable=True),
    sa.Column('accel_mps2', sa.Float(), nullable=True),
    sa.ForeignKeyConstraint(['job_id'], ['jobs.id'], name=op.f('fk_track_points_job_id_jobs'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['track_id'], ['tracks.id'], name=op.f('fk_track_points_track_id_tracks'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_track_points'))
    )
    op.create_geospatial_index('ix_track_points_geom', 'track_points', ['geom'], unique=False, postgresql_using='gist', postgresql_ops={})
    op.create_index('ix_track_points_job_t', 'track_points', ['job_id', 't'], unique=False)
    op.create_index('ix_track_points_track_frame', 'track_points', ['track_id', 'frame'], unique=False)


def downgrade() -> None:
    op.drop_index('ix_track_points_track_frame', table_name='track_points')
    op.drop_index('ix_track_points_job_t', table_name='track_points')
    op.drop_geospatial_index('ix_track_points_geom', table_name='track_points', postgresql_using='gist', column_name='geom')
    op.drop_geospatial_table('track_points')
    op.drop_index(op.f('ix_tracks_job_id'), table_name='tracks')
    op.drop_geospatial_index('idx_tracks_pixel_geom', table_name='tracks', postgresql_using='gist', column_name='pixel_geom')
    op.drop_geospatial_index('idx_tracks_geom', table_name='tracks', postgresql_using='gist', column_name='geom')
    op.drop_geospatial_table('tracks')
    op.drop_index(op.f('ix_segment_risk_job_id'), table_name='segment_risk')
    op.drop_table('segment_risk')
    op.drop_index(op.f('ix_jobs_video_id'), table_name='jobs')
    op.drop_index(op.f('ix_jobs_state'), table_name='jobs')
    op.drop_index(op.f('ix_jobs_site_id'), table_name='jobs')
    op.drop_table('jobs')
    op.drop_index(op.f('ix_video_sources_camera_id'), table_name='video_sources')
    op.drop_table('video_sources')
    op.drop_index(op.f('ix_scanlines_camera_id'), table_name='scanlines')
    op.drop_geospatial_index('idx_scanlines_world_geom', table_name='scanlines', postgresql_using='gist', column_name='world_geom')
    op.drop_geospatial_index('idx_scanlines_pixel_geom', table_name='scanlines', postgresql_using='gist', column_name='pixel_geom')
    op.drop_geospatial_table('scanlines')
    op.drop_index(op.f('ix_calibrations_camera_id'), table_name='calibrations')
    op.drop_geospatial_index('idx_calibrations_camera_geom', table_name='calibrations', postgresql_using='gist', column_name='camera_geom')
    op.drop_geospatial_table('calibrations')
    op.drop_index(op.f('ix_road_segments_site_id'), table_name='road_segments')
    op.drop_geospatial_index('idx_road_segments_geom', table_name='road_segments', postgresql_using='gist', column_name='geom')
    op.drop_geospatial_table('road_segments')
    op.drop_index(op.f('ix_cameras_site_id'), table_name='cameras')
    op.drop_table('cameras')
    op.drop_geospatial_index('idx_sites_geom', table_name='sites', postgresql_using='gist', column_name='geom')
    op.drop_geospatial_table('sites')
    sa.Enum(name="job_state").drop(op.get_bind(), checkfirst=True)
    # The extension may be shared with other schemas in the database; only drop it if unused.
    op.execute("DROP EXTENSION IF EXISTS postgis RESTRICT")
