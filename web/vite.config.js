// Vite builds the UI into the build tree (make web: vite build --outDir <build>/web); during
// development `npm run dev` proxies /api to a running `inspire serve` on port 8080.
import { defineConfig } from 'vite';

export default defineConfig({
  base: './',
  build: { outDir: 'dist', emptyOutDir: true, chunkSizeWarningLimit: 2000 },
  server: { proxy: { '/api': 'http://127.0.0.1:8080' } },
});
