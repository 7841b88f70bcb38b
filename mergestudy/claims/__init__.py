"""The paper's claims, each checked against the runs, and how a comparison gets its verdict."""
