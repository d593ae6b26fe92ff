"""tracks: a track's filter state and its epochs

Revision ID: 0005_tracks
Revises: 0004
Create Date: 2026-12-19 23:40:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op



revision: str = '0005_tracks'
down_revision: str | None = '0004'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('tracks',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('building_pk', sa.Integer(), nullable=False),
    sa.Column('building_id', sa.String(length=64), nullable=False),
    sa.Column('camera_id', sa.String(length=64), nullable=False),
    sa.Column('device_hash', sa.String(length=64), nullable=True),
    sa.Column('key_id', sa.String(length=64), nullable=True),
    sa.Column('sequence', sa.Integer(), nullable=False),
    sa.Column('state', sa.JSON(), nullable=False),
    sa.Column('level_ordinal', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('updated_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('expires_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['building_pk'], ['buildings.id'], name=op.f('fk_tracks_building_pk_buildings'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_tracks'))
    )
    op.create_index(op.f('ix_tracks_building_pk'), 'tracks', ['building_pk'], unique=False)
    op.create_index(op.f('ix_tracks_device_hash'), 'tracks', ['device_hash'], unique=False)
    op.create_index(op.f('ix_tracks_expires_at'), 'tracks', ['expires_at'], unique=False)
    op.create_table('track_epochs',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('track_id', sa.String(length=32), nullable=False),
    sa.Column('sequence', sa.Integer(), nullable=False),
    sa.Column('t_end', sa.Float(), nullable=True),
    sa.Column('nodes', sa.JSON(), nullable=False),
    sa.Column('outcomes', sa.JSON(), nullable=False),
    sa.Column('estimate', sa.JSON(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['track_id'], ['tracks.id'], name=op.f('fk_track_epochs_track_id_tracks'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_track_epochs')),
    sa.UniqueConstraint('track_id', 'sequence', name=op.f('uq_track_epochs_track_id_sequence'))
    )
    op.create_index(op.f('ix_track_epochs_track_id'), 'track_epochs', ['track_id'], unique=False)


def downgrade() -> None:
    op.drop_index(op.f('ix_track_epochs_track_id'), table_name='track_epochs')
    op.drop_table('track_epochs')
    op.drop_index(op.f('ix_tracks_expires_at'), table_name='tracks')
    op.drop_index(op.f('ix_tracks_device_hash'), table_name='tracks')
    op.drop_index(op.f('ix_tracks_building_pk'), table_name='tracks')
    op.drop_table('tracks')
