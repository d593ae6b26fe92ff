"""floor plans: one image per level and the control points that place it

Revision ID: 0007_floor_plans
Revises: 0006
Create Date: 2026-12-20 02:40:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = '0007_floor_plans'
down_revision: str | None = '0006'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('floor_plans',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('level_pk', sa.Integer(), nullable=False),
    sa.Column('media_type', sa.String(length=32), nullable=False),
    sa.Column('width_px', sa.Integer(), nullable=False),
    sa.Column('height_px', sa.Integer(), nullable=False),
    sa.Column('image', sa.LargeBinary(), nullable=False),
    sa.Column('size_bytes', sa.Integer(), nullable=False),
    sa.Column('sha256', sa.String(length=64), nullable=False),
    sa.Column('control_points', sa.JSON(), nullable=False),
    sa.Column('model', sa.String(length=16), nullable=True),
    sa.Column('version', sa.Integer(), nullable=False),
    sa.Column('updated_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['level_pk'], ['levels.id'], name=op.f('fk_floor_plans_level_pk_levels'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_floor_plans'))
    )
    op.create_index(op.f('ix_floor_plans_level_pk'), 'floor_plans', ['level_pk'], unique=True)


def downgrade() -> None:
    op.drop_index(op.f('ix_floor_plans_level_pk'), table_name='floor_plans')
    op.drop_table('floor_plans')
