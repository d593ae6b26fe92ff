"""fix frames: the raw frame of a logged frame fix, for buildings that set store_raw_frames

Revision ID: 0008_fix_frames
Revises: 0007_floor_plans
Create Date: 2026-12-20 02:45:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = '0008_fix_frames'
down_revision: str | None = '0007_floor_plans'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('fix_frames',
    sa.Column('fix_id', sa.Integer(), nullable=False),
    sa.Column('media_type', sa.String(length=32), nullable=False),
    sa.Column('data', sa.LargeBinary(), nullable=False),
    sa.ForeignKeyConstraint(['fix_id'], ['fix_log.id'], name=op.f('fk_fix_frames_fix_id_fix_log'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('fix_id', name=op.f('pk_fix_frames'))
    )


def downgrade() -> None:
    op.drop_table('fix_frames')
