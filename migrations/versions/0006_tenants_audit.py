"""tenants and audit: building-scoped keys, the audit log of admin and survey writes

Revision ID: 0006
Revises: 0005_tracks
Create Date: 2026-12-20 00:20:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = '0006'
down_revision: str | None = '0005_tracks'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table('api_keys') as batch:
        batch.add_column(sa.Column('buildings', sa.JSON(), nullable=True))
    op.create_table('audit_log',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('key_id', sa.String(length=64), nullable=False),
    sa.Column('key_name', sa.String(length=200), nullable=False),
    sa.Column('method', sa.String(length=8), nullable=False),
    sa.Column('route', sa.String(length=200), nullable=False),
    sa.Column('path', sa.String(length=500), nullable=False),
    sa.Column('building_id', sa.String(length=64), nullable=True),
    sa.Column('resource_id', sa.String(length=200), nullable=True),
    sa.Column('status', sa.Integer(), nullable=False),
    sa.Column('request_id', sa.String(length=64), nullable=False),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_audit_log'))
    )
    op.create_index(op.f('ix_audit_log_created_at'), 'audit_log', ['created_at'], unique=False)
    op.create_index(op.f('ix_audit_log_key_id'), 'audit_log', ['key_id'], unique=False)
    op.create_index(op.f('ix_audit_log_building_id'), 'audit_log', ['building_id'], unique=False)


def downgrade() -> None:
    op.drop_index(op.f('ix_audit_log_building_id'), table_name='audit_log')
    op.drop_index(op.f('ix_audit_log_key_id'), table_name='audit_log')
    op.drop_index(op.f('ix_audit_log_created_at'), table_name='audit_log')
    op.drop_table('audit_log')
    with op.batch_alter_table('api_keys') as batch:
        batch.drop_column('buildings')
