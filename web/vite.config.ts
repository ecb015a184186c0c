// Vite config: the app is served by `drivecoach serve --web-dir web/dist`;
// in development (`npm run dev`) API and WebSocket calls go to a server on
// DRIVECOACH_URL (default http://127.0.0.1:8080).
import { defineConfig } from 'vite';

const target = process.env.DRIVECOACH_URL ?? 'http://127.0.0.1:8080';

export default defineConfig({
  build: {
    outDir: 'dist',
    target: 'es2022',
    sourcemap: true,
    chunkSizeWarningLimit: 200,
  },
  server: {
    proxy: {
      '/api': { target, ws: true, changeOrigin: false },
      '/healthz': target,
    },
  },
});
