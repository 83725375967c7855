"""Teaching tools for the notebooks: the augmentation explorer (`widgets`) and the gradient examined three ways
(`gradients`). Built on the method (`tdcr_lite`), which never imports them."""
