"""The versioned motion library: Delta Lake tables, versions and tags, faiss indexes."""
