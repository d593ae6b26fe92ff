"""eval reports: evaluation reports published by onelamp eval --publish, per building

Revision ID: 0009_eval_reports
Revises: 0008_fix_frames
Create Date: 2026-12-20 05:30:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = '0009_eval_reports'
down_revision: str | None = '0008_fix_frames'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('eval_reports',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('report_id', sa.String(length=32), nullable=False),
    sa.Column('building_pk', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=200), nullable=False),
    sa.Column('dataset', sa.String(length=200), nullable=True),
    sa.Column('modes', sa.JSON(), nullable=False),
    sa.Column('algorithms', sa.JSON(), nullable=False),
    sa.Column('row_count', sa.Integer(), nullable=False),
    sa.Column('result_count', sa.Integer(), nullable=False),
    sa.Column('size_bytes', sa.Integer(), nullable=False),
    sa.Column('document', sa.LargeBinary(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['building_pk'], ['buildings.id'], name=op.f('fk_eval_reports_building_pk_buildings'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_eval_reports'))
    )
    op.create_index(op.f('ix_eval_reports_building_pk'), 'eval_reports', ['building_pk'], unique=False)
    op.create_index(op.f('ix_eval_reports_report_id'), 'eval_reports', ['report_id'], unique=True)


def downgrade() -> None:
    op.drop_index(op.f('ix_eval_reports_report_id'), table_name='eval_reports')
    op.drop_index(op.f('ix_eval_reports_building_pk'), table_name='eval_reports')
    op.drop_table('eval_reports')
