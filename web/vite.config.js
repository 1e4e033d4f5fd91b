import { defineConfig } from 'vite';

// The page is served by `kinemo serve --web web/dist`; during development, `npx vite`
// forwards API calls to a kinemo server on the default port.
export default defineConfig({
  base: '/',
  build: { outDir: 'dist', emptyOutDir: true, assetsInlineLimit: 0 },
  server: { proxy: { '/api': 'http://127.0.0.1:8080' } },
});
