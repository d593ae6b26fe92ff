"""change counters: the locate path's change epoch

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-14 02:50:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = '0004'
down_revision: str | None = '0003'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    table = op.create_table('change_counters',
    sa.Column('name', sa.String(length=32), nullable=False),
    sa.Column('value', sa.Integer(), nullable=False),
    sa.PrimaryKeyConstraint('name', name=op.f('pk_change_counters'))
    )
    op.bulk_insert(table, [{'name': 'locate-inputs', 'value': 0}])


def downgrade() -> None:
    op.drop_table('change_counters')
